"""Whether a refinement has reached a minimum already found: the quadratic model of a known minimum,
trusted within a small rotation and a fraction of the camera's distance (`in_basin`, `fits`, `near`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import INLINED

# The quadratic model of a minimum is trusted within this rotation (radians) and this
# fraction of the camera's distance to the luminaire.
_BASIN_ROTATION = 0.1


_BASIN_POSITION = 0.1


BASIN_TRACE = 1.0 + 2.0 * math.cos(_BASIN_ROTATION)


# ... and its sum of squares is the quadratic model's to this fraction.
_BASIN_FIT = 0.25


@njit(**INLINED)
def rows_dot(a, i, b, j):
    """Entry (i, j) of a b^T, for two 9-tuples (rows)."""
    return a[3 * i] * b[3 * j] + a[3 * i + 1] * b[3 * j + 1] + a[3 * i + 2] * b[3 * j + 2]


@njit(**INLINED)
def near(t, known_t, centre):
    """Whether position t is within a known minimum's position `known_t` by _BASIN_POSITION of
    that minimum's distance to the target's `centre` (a luminaire's)."""
    offset3, offset4, offset5 = t[0] - known_t[0], t[1] - known_t[1], t[2] - known_t[2]
    distance2 = (known_t[0] - centre[0]) ** 2 + (known_t[1] - centre[1]) ** 2 + (known_t[2] - centre[2]) ** 2
    return offset3 * offset3 + offset4 * offset4 + offset5 * offset5 <= _BASIN_POSITION**2 * distance2


@njit(**INLINED)
def _offset(q, t, known_q, known_t, factor):
    """The pose's offset from a known minimum's, (rotation, position) as a 6-tuple, the rotation
    as `factor` times vee(M - M^T), M = q known_q^T."""
    return (
        factor * (rows_dot(q, 2, known_q, 1) - rows_dot(q, 1, known_q, 2)),
        factor * (rows_dot(q, 0, known_q, 2) - rows_dot(q, 2, known_q, 0)),
        factor * (rows_dot(q, 1, known_q, 0) - rows_dot(q, 0, known_q, 1)),
        t[0] - known_t[0],
        t[1] - known_t[1],
        t[2] - known_t[2],
    )


@njit(**INLINED)
def _quadratic(o, h):
    """o^T H o for the 6-tuple o and H as `normal_equations`' 21-tuple (its upper triangle)."""
    return (
        h[0] * o[0] * o[0]
        + h[6] * o[1] * o[1]
        + h[11] * o[2] * o[2]
        + h[15] * o[3] * o[3]
        + h[18] * o[4] * o[4]
        + h[20] * o[5] * o[5]
        + 2.0
        * (
            o[0] * (h[1] * o[1] + h[2] * o[2] + h[3] * o[3] + h[4] * o[4] + h[5] * o[5])
            + o[1] * (h[7] * o[2] + h[8] * o[3] + h[9] * o[4] + h[10] * o[5])
            + o[2] * (h[12] * o[3] + h[13] * o[4] + h[14] * o[5])
            + o[3] * (h[16] * o[4] + h[17] * o[5])
            + o[4] * h[19] * o[5]
        )
    )


@njit(**INLINED)
def fits(cost, q, t, known_q, known_t, known_cost, known_upper):
    """Whether `cost` is a known minimum's plus the Gauss-Newton quadratic form (`known_upper`,
    `normal_equations`' 21-tuple) of the pose's offset from it, to _BASIN_FIT, with the rotation
    within _BASIN_ROTATION of the minimum's."""
    # The trace of M = q known_q^T is 1 + 2 cos(angle between them).
    trace = rows_dot(q, 0, known_q, 0) + rows_dot(q, 1, known_q, 1) + rows_dot(q, 2, known_q, 2)
    # The rotation offset as 2 tan(angle / 2) along the axis, 2 vee(M - M^T) / (1 + trace): the
    # rotation vector to within 0.1 % inside the basin, and free of trigonometric functions.
    factor = 2.0 / (1.0 + trace) if trace >= BASIN_TRACE else 0.0
    quadratic = _quadratic(_offset(q, t, known_q, known_t, factor), known_upper)
    fitted = abs(cost - known_cost - quadratic) <= _BASIN_FIT * quadratic + 1e-12 * (known_cost + quadratic)
    return (trace >= BASIN_TRACE) & fitted


@njit(**INLINED)
def model_rise(q, t, known_q, known_t, known_upper):
    """The rise of the sum of squares from a known minimum (pose known_q, known_t, normal matrix
    `known_upper`) to the pose q, t that the minimum's Gauss-Newton quadratic model predicts,
    pixels^2: the offset's quadratic form, the rotation offset as in `fits` (+inf for a half
    turn)."""
    trace = rows_dot(q, 0, known_q, 0) + rows_dot(q, 1, known_q, 1) + rows_dot(q, 2, known_q, 2)
    if not trace > -1.0:
        return np.inf
    return _quadratic(_offset(q, t, known_q, known_t, 2.0 / (1.0 + trace)), known_upper)


@njit(**INLINED)
def in_basin(cost, q, t, known_q, known_t, known_cost, known_upper, centre):
    """Whether a pose (world_from_camera `q`, 9-tuple, and position `t`, with sum of squares
    `cost`) lies in a known minimum's quadratic basin: `near` it and `fits` its quadratic model.
    A refinement from there would only converge to that minimum again. No branch, for the lane
    engine (`lockstep`)."""
    return near(t, known_t, centre) & fits(cost, q, t, known_q, known_t, known_cost, known_upper)
