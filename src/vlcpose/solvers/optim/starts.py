"""A block of scenes' starts: the poses each scene's refinements begin from, their sums of
squares and the order they are refined in.

BLOCK scenes at a time, in `soa` records: field f of the block's scene b at f * BLOCK + b. A
solver may extend the block with fields of its own after START_FIELDS (`luminaire_starts`); an
array of such blocks places block r's scene b at `at` = r * (its fields) * BLOCK + b, the `at`
every function here takes.
"""

from __future__ import annotations

from numba import njit

from ...jit.flags import INLINED
from .. import soa

# The starts of a scene: for a luminaire, both planar branches, absolute orientation and V-P4L.
STARTS = 4
BLOCK = 32
# A scene's starts (rotation rows, position), their sums of squares (+inf for one that is
# unusable), and `start_order`.
_START_ROTATION, _START_POSITION, _START_COST, _START_ORDER, START_FIELDS = soa.layout(
    9 * STARTS, 3 * STARTS, STARTS, STARTS
)


@njit(**INLINED)
def start_pose(starts, at, s):
    """Start s of the block scene at `at` (a scene record's `starts_at`): rotation (9-tuple)
    and position."""
    return start_rotation(starts, at, s), start_position(starts, at, s)


@njit(**INLINED)
def put_start(starts, at, s, q, t, cost):
    """Start s of the block scene at `at`: pose q (9-tuple), t, and its sum of squares."""
    soa.put9(starts, _START_ROTATION + 9 * s, at, BLOCK, q)
    soa.put3(starts, _START_POSITION + 3 * s, at, BLOCK, t)
    starts[(_START_COST + s) * BLOCK + at] = cost


@njit(**INLINED)
def cost_field(s):
    """The field of a block that holds the sum of squares of start s."""
    return _START_COST + s


@njit(**INLINED)
def start_position(starts, at, s):
    """The position (3-tuple) of start s of the block scene at `at`."""
    return soa.get3(starts, _START_POSITION + 3 * s, at, BLOCK)


@njit(**INLINED)
def start_rotation(starts, at, s):
    """The rotation (9-tuple, rows) of start s of the block scene at `at`."""
    return soa.get9(starts, _START_ROTATION + 9 * s, at, BLOCK)


@njit(**INLINED)
def cost_of_start(starts, at, s):
    """The sum of squares of start s of the block scene at `at` (+inf for an unusable one)."""
    return starts[(_START_COST + s) * BLOCK + at]


@njit(**INLINED)
def ordered_start(starts, at, k):
    """Which start of the block scene at `at` is refined k-th (`start_order`)."""
    return int(starts[(_START_ORDER + k) * BLOCK + at])


@njit(**INLINED)
def start_order(costs):
    """Which start comes first, second, ... in the order of their sums of squares `costs` (a
    4-tuple), the first of equal ones first. No branch, for `luminaire_starts.block_starts`'
    SIMD loop: the order a scene's starts are refined in is fixed before its refinements, so
    that `minima.next_start` need not search for it."""
    c0, c1, c2, c3 = costs
    # The ranks of starts 1..3: how many come before each.
    r1 = (c0 <= c1) + (c2 < c1) + (c3 < c1)
    r2 = (c0 <= c2) + (c1 <= c2) + (c3 < c2)
    r3 = (c0 <= c3) + (c1 <= c3) + (c2 <= c3)
    # The start of rank k: the one of starts 1..3 with that rank, else start 0.
    return (
        (r1 == 0) * 1 + (r2 == 0) * 2 + (r3 == 0) * 3,
        (r1 == 1) * 1 + (r2 == 1) * 2 + (r3 == 1) * 3,
        (r1 == 2) * 1 + (r2 == 2) * 2 + (r3 == 2) * 3,
        (r1 == 3) * 1 + (r2 == 3) * 2 + (r3 == 3) * 3,
    )


@njit(**INLINED)
def start_costs(starts, at):
    """The sums of squares of the block scene at `at`'s four starts, as a 4-tuple."""
    return (
        starts[_START_COST * BLOCK + at],
        starts[(_START_COST + 1) * BLOCK + at],
        starts[(_START_COST + 2) * BLOCK + at],
        starts[(_START_COST + 3) * BLOCK + at],
    )


@njit(**INLINED)
def put_order(starts, at, costs):
    """The block scene at `at`'s `start_order`, from its starts' sums of squares `costs`."""
    # Unrolled: indexing a tuple by a loop variable would stop `luminaire_starts.block_starts`'
    # vectorisation.
    o0, o1, o2, o3 = start_order(costs)
    starts[_START_ORDER * BLOCK + at] = o0
    starts[(_START_ORDER + 1) * BLOCK + at] = o1
    starts[(_START_ORDER + 2) * BLOCK + at] = o2
    starts[(_START_ORDER + 3) * BLOCK + at] = o3
