"""3-vectors as tuples inside compiled kernels: small pure functions that LLVM inlines into
them (`flags.INLINED`)."""

import math

from numba import njit

from ..jit.flags import INLINED


@njit(**INLINED)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**INLINED)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**INLINED)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(**INLINED)
def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@njit(**INLINED)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(**INLINED)
def unit(a):
    """(a / |a|, |a|); a zero vector stays zero. No branch, here and below: the kernels that
    use these run on several scenes at once in SIMD instructions (`lockstep`)."""
    n = norm(a)
    # One division where three would do: in SIMD instructions the divider is what the starts
    # wait on (`luminaire_starts.block_starts`).
    inverse = 1.0 / (n if n != 0.0 else 1.0)
    return (a[0] * inverse, a[1] * inverse, a[2] * inverse), n


@njit(**INLINED)
def unit_pair(c, s):
    """(cos, sin) of the angle atan2(s, c), computed without it: (c, s) / |(c, s)|, and (1, 0)
    for (0, 0) as atan2 gives; NaN stays NaN."""
    # Not math.hypot, a library call: the pairs here are sums of products of metres, far from
    # overflow.
    n = math.sqrt(c * c + s * s)
    zero = n == 0.0
    inverse = 1.0 / (1.0 if zero else n)
    return (1.0 if zero else c * inverse), s * inverse


@njit(**INLINED)
def column(m, j):
    """Column j of a 3 x 3 matrix given as three row 3-tuples."""
    return m[0][j], m[1][j], m[2][j]


@njit(**INLINED)
def row(array, i):
    return (array[i, 0], array[i, 1], array[i, 2])


@njit(**INLINED)
def rows4(array):
    """The four rows of a (4, 3) array as 3-tuples: the form the scene kernels take points in."""
    return row(array, 0), row(array, 1), row(array, 2), row(array, 3)


@njit(**INLINED)
def centroid(points):
    """The mean of four points (3-tuples)."""
    return (
        0.25 * (points[0][0] + points[1][0] + points[2][0] + points[3][0]),
        0.25 * (points[0][1] + points[1][1] + points[2][1] + points[3][1]),
        0.25 * (points[0][2] + points[1][2] + points[2][2] + points[3][2]),
    )
