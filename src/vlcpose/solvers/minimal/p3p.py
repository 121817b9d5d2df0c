"""P3P: the camera poses that put three known world points on three given viewing rays.

`ml` takes these as starts where Section III cannot give its two (a luminaire seen near
edge-on): unlike the homography's planar branches, a pose that fits three of the four points
exactly needs no estimate of the camera's distance, and puts those three in front of the
camera by construction.

The depths lambda_i > 0 along the unit rays f_i satisfy, for each pair,
lambda_i^2 + lambda_j^2 - 2 c_ij lambda_i lambda_j = d_ij^2 (c_ij = f_i . f_j, d_ij the world
distance). With lambda_2 = u lambda_1 and lambda_3 = v lambda_1, the difference of the (1, 3)
and (2, 3) equations, each divided by the (1, 2) one, is linear in v, v = N(u) / D(u), and the
(1, 3) equation then leaves a quartic in u (an elimination as old as Grunert's, 1841). Its real
roots are bracketed between those of its derivatives and found by bisection. Where D(u) = 0 at
a solution, N vanishes too and the root is double; noise can then make it a complex pair, so
the derivative's roots are candidates too. For each candidate, lambda_3 comes from the (1, 3)
equation (both of its roots, not N / D, which is 0 / 0 there) and Newton's method on the three
distance equations keeps the depths that solve them. A camera on the cylinder through the
points' circumcircle, normal to their plane, is P3P's own degeneracy (the solution is double
there), where the poses lose about half their digits. Scalar code, for the few scenes that
need it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import COUNTING, INLINED
from ..vec3 import cross, dot, scale, sub, unit

# Most poses one triple gives: the quartic's real roots.
MAX_POSES = 4
_BISECTIONS = 200
_NEWTON = 8
# A polished solution's distance equations hold to this fraction of each distance squared.
_FIT = 1e-10
# Solutions whose depths agree to this fraction are one.
_SAME = 1e-7


@njit(**INLINED)
def _horner(c, n, x):
    """The polynomial c[0] x^n + ... + c[n] at x."""
    value = c[0]
    for i in range(1, n + 1):
        value = value * x + c[i]
    return value


@njit(cache=True, error_model="numpy")
def _bisect(c, n, a, b):
    """A root of the degree-n polynomial c in [a, b], where it changes sign; NaN if it does not."""
    fa, fb = _horner(c, n, a), _horner(c, n, b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if (fa < 0.0) == (fb < 0.0):
        return np.nan
    for _ in range(_BISECTIONS):
        m = 0.5 * (a + b)
        if m <= a or m >= b:
            break
        fm = _horner(c, n, m)
        if fm == 0.0:
            return m
        if (fm < 0.0) == (fa < 0.0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


@njit(**COUNTING)
def _derivative(c, n):
    """The derivative of the degree-n polynomial c."""
    out = np.empty(n)
    for i in range(n):
        out[i] = c[i] * (n - i)
    return out


@njit(cache=True, error_model="numpy")
def _roots_between(c, n, low, high, critical, count, out):
    """The real roots of the degree-n polynomial c in [low, high], ascending, into out, given the
    `count` real roots of its derivative there (`critical`, ascending); returns how many. Between
    consecutive ones the polynomial is monotone, so each interval holds at most one root, found
    by bisection. A double root, where the polynomial only touches zero, is missed."""
    found = 0
    for k in range(count + 1):
        a = low if k == 0 else critical[k - 1]
        b = high if k == count else critical[k]
        root = _bisect(c, n, a, b)
        # A root at a shared end is found from both sides: keep it once.
        if math.isfinite(root) and (found == 0 or root > out[found - 1]):
            out[found] = root
            found += 1
    return found


@njit(cache=True, error_model="numpy")
def _roots_in(c, n, low, high, out):
    """The real roots of the degree-n polynomial c (n <= 4, c[0] != 0) in [low, high], ascending,
    into out (room for n); returns how many: `_roots_between` the derivative's, found the same
    way down to a linear polynomial."""
    if n == 1:
        root = -c[1] / c[0]
        if low <= root <= high:
            out[0] = root
            return 1
        return 0
    critical = np.empty(n - 1)
    count = _roots_in(_derivative(c, n), n - 1, low, high, critical)
    return _roots_between(c, n, low, high, critical, count, out)


@njit(**COUNTING)
def _multiply(a, b):
    """The product of two polynomials (coefficient arrays, highest power first)."""
    out = np.zeros(a.shape[0] + b.shape[0] - 1)
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            out[i + j] += a[i] * b[j]
    return out


@njit(cache=True, error_model="numpy")
def _quartic(c12, c13, c23, k1, k2):
    """The quartic in u = lambda_2 / lambda_1 (highest power first) that every solution's u is
    a root of; k1 = d23^2 / d12^2, k2 = d13^2 / d12^2."""
    # g(u) = 1 + u^2 - 2 c12 u: |f_1 - u f_2|^2, the (1, 2) distance over lambda_1, squared.
    g = np.array([1.0, -2.0 * c12, 1.0])
    # N(u) = 1 - u^2 + (k1 - k2) g(u) and D(u) = 2 (c13 - c23 u).
    numerator = np.array([-1.0, 0.0, 1.0]) + (k1 - k2) * g
    denominator = np.array([-2.0 * c23, 2.0 * c13])
    # The (1, 3) equation over lambda_1^2, times D^2: N^2 - 2 c13 N D + (1 - k2 g) D^2 = 0.
    square = _multiply(numerator, numerator)
    mixed = _multiply(numerator, denominator)
    rest = _multiply(np.array([0.0, 0.0, 1.0]) - k2 * g, _multiply(denominator, denominator))
    quartic = square + rest
    quartic[1:] -= 2.0 * c13 * mixed
    return quartic


@njit(**INLINED)
def _polish(l1, l2, l3, c12, c13, c23, d12, d13, d23):
    """Newton's method on the three distance equations in the depths."""
    for _ in range(_NEWTON):
        f12 = l1 * l1 + l2 * l2 - 2.0 * c12 * l1 * l2 - d12 * d12
        f13 = l1 * l1 + l3 * l3 - 2.0 * c13 * l1 * l3 - d13 * d13
        f23 = l2 * l2 + l3 * l3 - 2.0 * c23 * l2 * l3 - d23 * d23
        # Rows: d f12, d f13, d f23 by (l1, l2, l3), halved.
        a00, a01, a02 = l1 - c12 * l2, l2 - c12 * l1, 0.0
        a10, a11, a12 = l1 - c13 * l3, 0.0, l3 - c13 * l1
        a20, a21, a22 = 0.0, l2 - c23 * l3, l3 - c23 * l2
        det = a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)
        if not abs(det) > 0.0:
            break
        b0, b1, b2 = 0.5 * f12, 0.5 * f13, 0.5 * f23
        x0 = (b0 * (a11 * a22 - a12 * a21) - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a21 - a11 * b2)) / det
        x1 = (a00 * (b1 * a22 - a12 * b2) - b0 * (a10 * a22 - a12 * a20) + a02 * (a10 * b2 - b1 * a20)) / det
        x2 = (a00 * (a11 * b2 - b1 * a21) - a01 * (a10 * b2 - b1 * a20) + b0 * (a10 * a21 - a11 * a20)) / det
        l1, l2, l3 = l1 - x0, l2 - x1, l3 - x2
    return l1, l2, l3


@njit(**INLINED)
def _fits(l1, l2, l3, c12, c13, c23, d12, d13, d23):
    """Whether the depths solve the three distance equations, to _FIT of each distance squared."""
    f12 = l1 * l1 + l2 * l2 - 2.0 * c12 * l1 * l2 - d12 * d12
    f13 = l1 * l1 + l3 * l3 - 2.0 * c13 * l1 * l3 - d13 * d13
    f23 = l2 * l2 + l3 * l3 - 2.0 * c23 * l2 * l3 - d23 * d23
    return abs(f12) <= _FIT * d12 * d12 and abs(f13) <= _FIT * d13 * d13 and abs(f23) <= _FIT * d23 * d23


@njit(**INLINED)
def _frame(a, b, c):
    """The orthonormal frame of triangle a, b, c (3-tuples) as its three axes: along b - a, then
    in the triangle's plane, then its normal."""
    e0 = unit(sub(b, a))[0]
    e2 = unit(cross(e0, sub(c, a)))[0]
    return e0, cross(e2, e0), e2


@njit(cache=True, error_model="numpy")
def poses(rays, points, rotation, position):
    """The poses that put world points `points` (three 3-tuples, metres) on the camera's viewing
    rays `rays` (three 3-tuples, any positive scale), each point in front of the camera:
    world_from_camera rotations into rotation (MAX_POSES, 3, 3) and camera centres into
    position (MAX_POSES, 3). Returns how many (0 to MAX_POSES); 0 for collinear points."""
    f1, f2, f3 = unit(rays[0])[0], unit(rays[1])[0], unit(rays[2])[0]
    p1, p2, p3 = points
    d12, d13, d23 = unit(sub(p1, p2))[1], unit(sub(p1, p3))[1], unit(sub(p2, p3))[1]
    c12, c13, c23 = dot(f1, f2), dot(f1, f3), dot(f2, f3)
    # Collinear points fix no rotation about their line.
    area = unit(cross(sub(p2, p1), sub(p3, p1)))[1]
    if not area > 1e-12 * d12 * d13:
        return 0
    k1, k2 = (d23 / d12) ** 2, (d13 / d12) ** 2
    quartic = _quartic(c12, c13, c23, k1, k2)
    # The leading coefficient vanishes in special configurations: drop powers that are zero
    # to rounding against the polynomial's scale.
    size = 0.0
    for i in range(5):
        size = max(size, abs(quartic[i]))
    first = 0
    while first < 4 and abs(quartic[first]) <= 1e-14 * size:
        first += 1
    if first == 4:
        return 0
    degree = 4 - first
    c = quartic[first:]
    # Cauchy's bound on the roots' size.
    bound = 0.0
    for i in range(1, degree + 1):
        bound = max(bound, abs(c[i] / c[0]))
    # The candidates for u: the quartic's roots and, after them, its derivative's. A root where
    # D(u) = 0 too is double, and noise can make the pair complex: the derivative's root there,
    # polished below like the rest, catches it.
    candidates = np.empty(2 * degree)
    critical = candidates[degree:]
    count = _roots_in(_derivative(c, degree), degree - 1, 0.0, 1.0 + bound, critical) if degree > 1 else 0
    roots = _roots_between(c, degree, 0.0, 1.0 + bound, critical, count, candidates)
    candidates[roots : roots + count] = critical[:count].copy()
    count += roots
    world = _frame(p1, p2, p3)
    depths = np.empty((MAX_POSES, 3))
    found = 0
    for k in range(count):
        u = candidates[k]
        g = 1.0 + u * u - 2.0 * c12 * u
        if not g > 0.0:
            continue
        l1 = d12 / math.sqrt(g)
        # lambda_3 from the (1, 3) equation, both roots; Newton's method on all three equations
        # keeps those that are solutions. Not v = N / D, which is 0 / 0 at a double root.
        root = math.sqrt(max(0.0, d13 * d13 - l1 * l1 * (1.0 - c13 * c13)))
        for sign in (1.0, -1.0):
            l1p, l2p, l3p = _polish(l1, u * l1, c13 * l1 + sign * root, c12, c13, c23, d12, d13, d23)
            if not (l1p > 0.0 and l2p > 0.0 and l3p > 0.0 and _fits(l1p, l2p, l3p, c12, c13, c23, d12, d13, d23)):
                continue
            known = False
            for m in range(found):
                known |= abs(depths[m, 0] - l1p) + abs(depths[m, 1] - l2p) + abs(depths[m, 2] - l3p) <= _SAME * (
                    l1p + l2p + l3p
                )
            if known or found == MAX_POSES:
                continue
            depths[found, 0], depths[found, 1], depths[found, 2] = l1p, l2p, l3p
            found += 1
    for m in range(found):
        l1, l2, l3 = depths[m, 0], depths[m, 1], depths[m, 2]
        x1, x2, x3 = scale(f1, l1), scale(f2, l2), scale(f3, l3)
        camera = _frame(x1, x2, x3)
        # world_from_camera = W C^T, with the frames' axes as the columns of W and C.
        for i in range(3):
            for j in range(3):
                rotation[m, i, j] = world[0][i] * camera[0][j] + world[1][i] * camera[1][j] + world[2][i] * camera[2][j]
        for i in range(3):
            position[m, i] = p1[i] - (rotation[m, i, 0] * x1[0] + rotation[m, i, 1] * x1[1] + rotation[m, i, 2] * x1[2])
    return found
