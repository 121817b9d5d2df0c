"""A scene's record between its refinements, and what it comes to: the distinct minima its
refinements reached, which of its starts have been taken and where its starts are (`starts`);
the start to refine next (`next_start`), and the outcome (`settle`: the best minimum, and the
ambiguity test, a second minimum as plausible).

The record is a `soa` record: field f of the record in `slot` at f * stride + slot; one slot
(stride 1) for a single scene, one per lane in `lockstep`, whose lanes keep their own fields
after SCENE_FIELDS. It does not copy the scene's starts: it says where they are.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ... import status
from ...jit.flags import INLINED
from .. import soa
from .basins import BASIN_TRACE, fits, in_basin, model_rise, near, rows_dot
from .normal_equations import NO_INVERSE, normal_inverse
from .starts import STARTS, cost_of_start, ordered_start, start_pose, start_position, start_rotation
from .verdict import MAX_RELATIVE_DEVIATION

# The minima found (at most one per start: rotation rows, position, sum of squares, J^T J as
# `normal_equations` gives it), how many, how many of the starts `next_start` has taken, and
# where the starts are (`starts_at`).
(_FOUND_ROTATION, _FOUND_POSITION, _FOUND_COST, _FOUND_UPPER, _FOUND_COUNT, _TAKEN, _STARTS_AT, SCENE_FIELDS) = (
    soa.layout(9 * STARTS, 3 * STARTS, STARTS, 21 * STARTS, 1, 1, 1)
)
# Two poses closer than this (radians, and metres relative to their distance) are one minimum.
_SAME_ROTATION = 1e-5
_SAME_POSITION = 1e-5
_SAME_TRACE = 1.0 + 2.0 * math.cos(_SAME_ROTATION)
_NO_ROTATION, _NO_POSITION = (math.nan,) * 9, (math.nan,) * 3
# `first_minimum` of a record that has none.
_NO_MINIMUM = (_NO_ROTATION, _NO_POSITION, math.nan, NO_INVERSE)
# `settle`'s result for a scene without a pose.
NO_SCENE = (status.DEGENERATE, math.nan, _NO_ROTATION, _NO_POSITION, _NO_ROTATION, _NO_POSITION, NO_INVERSE)
# The starts that are the two branches of a planar target's two-fold ambiguity
# (`luminaire_starts`: starts 0 and 1, from the homography).
BRANCH_STARTS = 2


@njit(**INLINED)
def starts_at(scene, slot, stride):
    """Where the starts of the scene record in `slot` are: `starts.start_pose`'s `at`."""
    return int(scene[_STARTS_AT * stride + slot])


@njit(**INLINED)
def put_starts_at(scene, slot, stride, at):
    """The starts of the scene record in `slot` are now those of the block scene at `at`."""
    scene[_STARTS_AT * stride + slot] = at


@njit(**INLINED)
def with_starts_at(scene, slot, stride, at):
    """The scene record in `slot` emptied of minima, with none of its starts taken, and its
    starts those of the block scene at `at`."""
    scene[_FOUND_COUNT * stride + slot] = 0.0
    scene[_TAKEN * stride + slot] = 0.0
    put_starts_at(scene, slot, stride, at)


@njit(**INLINED)
def found_count(scene, slot, stride):
    """How many minima the scene record in `slot` holds."""
    return int(scene[_FOUND_COUNT * stride + slot])


@njit(**INLINED)
def found_minimum(scene, slot, stride, k):
    """Minimum k of the scene record in `slot`: rotation (9-tuple), position, sum of squares
    and normal matrix (`normal_equations`' 21-tuple)."""
    return (
        soa.get9(scene, _FOUND_ROTATION + 9 * k, slot, stride),
        soa.get3(scene, _FOUND_POSITION + 3 * k, slot, stride),
        soa.get(scene, _FOUND_COST + k, slot, stride),
        soa.get21(scene, _FOUND_UPPER + 21 * k, slot, stride),
    )


@njit(**INLINED)
def first_minimum(scene, slot, stride):
    """Whether the scene record in `slot` holds a minimum, and its first (`found_minimum`; NaN
    when it has none): the one whose basin ends a refinement (`refinement.refine`)."""
    known = found_count(scene, slot, stride) > 0
    return known, found_minimum(scene, slot, stride, 0) if known else _NO_MINIMUM


@njit(**INLINED)
def best_found(scene, slot, stride):
    """Which minimum of the scene record in `slot` has the least sum of squares (the first of
    equal ones); 0 when it has none."""
    best = 0
    for k in range(1, found_count(scene, slot, stride)):
        if scene[(_FOUND_COST + k) * stride + slot] < scene[(_FOUND_COST + best) * stride + slot]:
            best = k
    return best


@njit(**INLINED)
def screen_cost(scene, slot, stride, limit, screen):
    """The model minimum past which the scene's next start is screened out: `screen` (SCREEN)
    times the larger of `limit` and its best minimum's sum of squares; +inf before its first
    minimum."""
    if found_count(scene, slot, stride) == 0:
        return np.inf
    return screen * max(limit, scene[(_FOUND_COST + best_found(scene, slot, stride)) * stride + slot])


@njit(**INLINED)
def known_basin(scene, slot, stride, k, cost, q, t, centre):
    """`in_basin` for minimum k of the scene record in `slot`."""
    known_q, known_t, known_cost, known_upper = found_minimum(scene, slot, stride, k)
    return in_basin(cost, q, t, known_q, known_t, known_cost, known_upper, centre)


@njit(**INLINED)
def next_start(scene, slot, stride, starts, centre):
    """The start of the scene record in `slot` to refine next (its starts in `starts`, an
    array of blocks): the next one in their `start_order` that is usable and not already in a
    found minimum's quadratic basin; -1 when none is left. Marks it taken."""
    count = found_count(scene, slot, stride)
    at = starts_at(scene, slot, stride)
    for taken in range(int(scene[_TAKEN * stride + slot]), STARTS):
        s = ordered_start(starts, at, taken)
        cost = cost_of_start(starts, at, s)
        if not cost < np.inf:
            break
        t = start_position(starts, at, s)
        known = False
        for k in range(count):
            # `known_basin` in its two parts: the minimum's rotation and normal matrix are read
            # only when the start is near it.
            known_t = soa.get3(scene, _FOUND_POSITION + 3 * k, slot, stride)
            if near(t, known_t, centre):
                known_q, _, known_cost, known_upper = found_minimum(scene, slot, stride, k)
                known = fits(cost, start_rotation(starts, at, s), t, known_q, known_t, known_cost, known_upper)
                if known:
                    break
        if not known:
            scene[_TAKEN * stride + slot] = taken + 1.0
            return s
    scene[_TAKEN * stride + slot] = STARTS
    return -1


@njit(**INLINED)
def record(scene, slot, stride, cost, q, t, upper, centre):
    """Keep a refinement's minimum (pose q, t as tuples, sum of squares `cost`, normal matrix
    `upper`) in the scene record in `slot`: a copy of a found one (to _SAME_ROTATION,
    _SAME_POSITION) only lowers its sum of squares."""
    count = found_count(scene, slot, stride)
    distance = math.sqrt((t[0] - centre[0]) ** 2 + (t[1] - centre[1]) ** 2 + (t[2] - centre[2]) ** 2)
    duplicate = -1
    for k in range(count):
        if not _distinct(
            q,
            t,
            soa.get9(scene, _FOUND_ROTATION + 9 * k, slot, stride),
            soa.get3(scene, _FOUND_POSITION + 3 * k, slot, stride),
            _SAME_POSITION * distance,
        ):
            duplicate = k
    if duplicate >= 0:
        field = (_FOUND_COST + duplicate) * stride + slot
        scene[field] = min(scene[field], cost)
        return
    soa.put9(scene, _FOUND_ROTATION + 9 * count, slot, stride, q)
    soa.put3(scene, _FOUND_POSITION + 3 * count, slot, stride, t)
    scene[(_FOUND_COST + count) * stride + slot] = cost
    soa.put21(scene, _FOUND_UPPER + 21 * count, slot, stride, upper)
    scene[_FOUND_COUNT * stride + slot] = count + 1


@njit(**INLINED)
def _distinct(q_a, t_a, q_b, t_b, position_tolerance):
    """Whether two poses (9-tuple rotations, 3-tuple positions) differ by more than
    _SAME_ROTATION or `position_tolerance` (metres): the rotation between them turns by more
    than _SAME_ROTATION exactly when its trace is below _SAME_TRACE."""
    trace = 0.0
    for i in range(9):
        trace += q_a[i] * q_b[i]
    gap = math.sqrt((t_a[0] - t_b[0]) ** 2 + (t_a[1] - t_b[1]) ** 2 + (t_a[2] - t_b[2]) ** 2)
    return not trace >= _SAME_TRACE or gap > position_tolerance


@njit(**INLINED)
def inside(t, box, margin):
    """Whether position t (3-tuple) lies in box = (xmin, ymin, zmin, xmax, ymax, zmax) widened
    by `margin` (3-tuple, metres) on each axis; `UNBOUNDED` holds every finite position."""
    return (
        (box[0] - margin[0] <= t[0])
        & (t[0] <= box[3] + margin[0])
        & (box[1] - margin[1] <= t[1])
        & (t[1] <= box[4] + margin[1])
        & (box[2] - margin[2] <= t[2])
        & (t[2] <= box[5] + margin[2])
    )


UNBOUNDED = (-np.inf, -np.inf, -np.inf, np.inf, np.inf, np.inf)
# A minimum is outside the bounds when its position is outside by more than this many of its own
# standard deviations on an axis: the box bounds the true position, and a camera by a wall or on
# the floor has estimates on both sides of it (docs/performance.md, "Behind the comments" 6).
BOUNDS_SIGMAS = 3.0


@njit(**INLINED)
def _found_inside(scene, slot, stride, k, box, scale):
    """`inside` for minimum k of the scene record in `slot`, with a margin of BOUNDS_SIGMAS of its
    position's standard deviations (`scale` is sigma_px^2; none where its normal matrix is
    singular)."""
    t = soa.get3(scene, _FOUND_POSITION + 3 * k, slot, stride)
    if inside(t, box, (0.0, 0.0, 0.0)):
        # Inside without a margin (every minimum when there are no bounds): no inverse to take
        # (docs/performance.md, "Behind the comments" 7).
        return True
    _, inverse = normal_inverse(soa.get21(scene, _FOUND_UPPER + 21 * k, slot, stride))
    # The position's variances, the diagonal entries 15, 18 and 20 of the 21-tuple.
    vx, vy, vz = scale * inverse[15], scale * inverse[18], scale * inverse[20]
    margin = (
        BOUNDS_SIGMAS * math.sqrt(vx) if vx > 0.0 else 0.0,
        BOUNDS_SIGMAS * math.sqrt(vy) if vy > 0.0 else 0.0,
        BOUNDS_SIGMAS * math.sqrt(vz) if vz > 0.0 else 0.0,
    )
    return inside(t, box, margin)


@njit(**INLINED)
def settle(scene, slot, stride, limit, box, scale, starts, centre, branches):
    """The best minimum of the scene record in `slot` among those whose position is inside `box`
    (`_found_inside`, `scale` = sigma_px^2), and the runner-up among those when it makes the scene
    "ambiguous" (its sum of squares
    within `limit`, pixels^2): (status code ("inconsistent" when the best's sum of squares
    exceeds `limit`), the best's sum of squares, its rotation (9-tuple) and position, the
    alternative's (NaN unless "ambiguous"), and the inverse of the best's normal matrix as
    `normal_equations`' 21-tuple (`put_scene` writes it); `NO_SCENE` when no minimum was found.
    A minimum outside the box never wins: when every one is outside, the best of them comes
    back as "out-of-bounds". With `branches` (a luminaire's scene, whose starts 0 and 1 in
    `starts`, an array of blocks, are the planar ambiguity's branches), a scene that no second
    minimum makes ambiguous is "ambiguous" still when a branch start apart from the best
    minimum fits within `limit` (`merged_branch`), that start its alternative."""
    count = found_count(scene, slot, stride)
    if count == 0:
        return NO_SCENE
    # The first of equal ones, as `best_found`.
    best, alternative = -1, -1
    for k in range(count):
        if _found_inside(scene, slot, stride, k, box, scale) and (
            best < 0 or scene[(_FOUND_COST + k) * stride + slot] < scene[(_FOUND_COST + best) * stride + slot]
        ):
            best = k
    out_of_bounds = best < 0
    if out_of_bounds:
        best = best_found(scene, slot, stride)
    for k in range(count):
        if (
            k != best
            and not out_of_bounds
            and _found_inside(scene, slot, stride, k, box, scale)
            and (
                alternative < 0
                or scene[(_FOUND_COST + k) * stride + slot] < scene[(_FOUND_COST + alternative) * stride + slot]
            )
        ):
            alternative = k
    q, t, cost, upper = found_minimum(scene, slot, stride, best)
    definite, inverse = normal_inverse(upper)
    ambiguous = definite and alternative >= 0 and scene[(_FOUND_COST + alternative) * stride + slot] <= limit
    alternative_q, alternative_t = _NO_ROTATION, _NO_POSITION
    if ambiguous:
        alternative_q = soa.get9(scene, _FOUND_ROTATION + 9 * alternative, slot, stride)
        alternative_t = soa.get3(scene, _FOUND_POSITION + 3 * alternative, slot, stride)
    if (
        branches
        and definite
        and not ambiguous
        and not out_of_bounds
        and cost <= limit
        and certain(t, inverse, scale, centre)
    ):
        branch = merged_branch(starts, starts_at(scene, slot, stride), q, t, upper, limit, box, centre)
        if branch >= 0:
            ambiguous = True
            alternative_q, alternative_t = start_pose(starts, starts_at(scene, slot, stride), branch)
    code = status.OK
    if not definite:
        code = status.DEGENERATE
    elif out_of_bounds:
        code = status.OUT_OF_BOUNDS
    elif ambiguous:
        code = status.AMBIGUOUS
    elif cost > limit:
        code = status.INCONSISTENT
    return code, cost, q, t, alternative_q, alternative_t, inverse


@njit(**INLINED)
def merged_branch(starts, at, q, t, upper, limit, box, centre):
    """Which planar branch start of the block scene at `at` (of the first BRANCH_STARTS) lies
    apart from the best minimum (rotation q, 9-tuple, position t and normal matrix `upper`:
    outside its basin's reach, `basins.near` and `BASIN_TRACE`), inside `box`, with a sum of
    squares within `limit` where the minimum's quadratic model puts it beyond (`model_rise`), the
    least such; -1 for none. Such a start was refined (a start within the limit is never screened
    out) and reached no minimum of its own: it joined the best's basin, or a second minimum
    within the limit would have made the scene ambiguous. The two wells of the planar ambiguity
    have then merged into one valley, whose minimum lies at one end of it, and the data do not
    exclude the other end, where the branch starts, while the minimum's first-order covariance
    (its quadratic model) does: it covers neither the valley nor the camera's place in it
    (docs/paper.md, "Two wells merged")."""
    least, least_cost = -1, np.inf
    for s in range(BRANCH_STARTS):
        cost = cost_of_start(starts, at, s)
        branch_q, branch_t = start_pose(starts, at, s)
        trace = rows_dot(q, 0, branch_q, 0) + rows_dot(q, 1, branch_q, 1) + rows_dot(q, 2, branch_q, 2)
        is_apart = not (near(branch_t, t, centre) and trace >= BASIN_TRACE)
        if (
            cost <= limit
            and cost < least_cost
            and is_apart
            and inside(branch_t, box, (0.0, 0.0, 0.0))
            and model_rise(branch_q, branch_t, q, t, upper) > limit
        ):
            least, least_cost = s, cost
    return least


@njit(**INLINED)
def certain(t, inverse, scale, centre):
    """Whether a minimum at position t, with the inverse of its normal matrix `inverse` (the
    21-tuple) and sigma_px^2 `scale`, would pass `verdict.assessed_status`'s test of its spread:
    one that fails is "uncertain" whatever else `settle` finds, and stays so."""
    spread = scale * (inverse[15] + inverse[18] + inverse[20])
    distance2 = (t[0] - centre[0]) ** 2 + (t[1] - centre[1]) ** 2 + (t[2] - centre[2]) ** 2
    return math.sqrt(spread / distance2) <= MAX_RELATIVE_DEVIATION
