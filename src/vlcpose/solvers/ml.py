"""Maximum-likelihood pose: Levenberg-Marquardt on the reprojection error over the 6-DoF pose.

The pose is parametrised as in docs/conventions.md ("Uncertainty"): a rotation perturbation
omega in the world frame, R = exp([omega]x) R0, and the camera position t in the world. Each
scene is refined from several starts; every accepted step keeps all four vertices in front of
the camera (cheirality), so a refinement cannot slide to the mirror pose behind the camera,
which reprojects identically. `solve_one` is the whole solver from pixels to status for one
scene, and `lockstep.solve_batch` runs the same steps on a batch, several scenes at a time;
`maximum_likelihood` refines from starts given (the benchmark's truth-started oracle).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from .. import status
from ..errors import ShapeError
from ..camera import distort, distort_jacobian, undistort
from .absolute_orientation import absolute_orientation
from .camera_frame import REASON_HORIZON, REASON_NON_CONVEX, REASON_NONE, reconstruct_scene
from .planar import adjugate, planar_branches, square_to_quad
from . import p3p, soa
from .vec3 import centroid, row, rows4, scale
from .vp4l import SceneEstimate, basic_row, dh_row, plan_pose

# A refinement from one planar branch can crawl to a saddle between the branches, leave it and
# descend to the other's minimum, in more than 30 iterations (bench_accuracy's 20 cm and 4 px
# conditions), and at 4 px in more than 100: cut short, it left a pose that was no minimum within
# the chi-square limit, and the scene was called "ambiguous". Only such crawls run long, so the
# cap costs nothing elsewhere; 10,000 gave the same results as 1000 on 320,000 scenes.
MAX_ITERATIONS = 1000
ATTEMPTS = 12
DAMPING_START = 1e-6
DAMPING_REJECTED = 1e-4
DAMPING_FLOOR = 1e-12
# Floating-point contraction and reassociation only: NaN and infinity keep their meaning.
FAST = {"contract", "reassoc", "arcp", "nsz"}
# Every kernel divides under NumPy's error model: a division by zero gives an infinity or NaN,
# which the tests that follow it catch (`> 0.0`, `isfinite`), where Python's model would raise;
# and a division that cannot raise is one the compiler can run in SIMD lanes (`lockstep`).
# Two poses closer than this (radians, and metres relative to their distance) are one minimum.
_SAME_ROTATION = 1e-5
_SAME_POSITION = 1e-5
_SAME_TRACE = 1.0 + 2.0 * math.cos(_SAME_ROTATION)
# Stop when the step's predicted decrease is below this fraction of the cost (far below the
# noise: the pose moves by about 1e-5 of its standard deviation), or the cost is exact.
CONVERGED = 1e-10
EXACT_COST = 1e-24
# A minimum whose sum of squares exceeds `implausible` (4 times the chi-square limit) is never
# returned as ok nor makes a scene ambiguous: it is located to this looser fraction of its cost,
# which Gauss-Newton, converging only linearly on large residuals, reaches in far fewer steps.
CONVERGED_IMPLAUSIBLE = 1e-4
IMPLAUSIBLE = 4.0
# A start of a scene that has a minimum already is not refined when, at the start, the
# Gauss-Newton model promises a decrease of at most SCREEN_DECREASE of the sum of squares and its
# own minimum (the sum of squares less that decrease) exceeds SCREEN times the larger of the
# chi-square limit and the best minimum found: the minimum it leads to could neither be the best
# nor make the scene ambiguous. Measured on the bench_accuracy conditions (20,000 scenes each),
# no start so screened would have reached a new minimum below 5.6 times that larger sum of
# squares (some crawl into the best minimum's own basin, which is known). The same test after
# later steps, or at 4 or 8 times, stopped refinements that went on past a saddle between the
# two planar branches, where the model promises little, to a sum of squares tens of times lower,
# some of them within the chi-square limit.
SCREEN = 16.0
SCREEN_DECREASE = 0.25
# The quadratic model of a minimum is trusted within this rotation (radians) and this
# fraction of the camera's distance to the luminaire.
_BASIN_ROTATION = 0.1
_BASIN_POSITION = 0.1
_BASIN_TRACE = 1.0 + 2.0 * math.cos(_BASIN_ROTATION)
# ... and its sum of squares is the quadratic model's to this fraction.
_BASIN_FIT = 0.25
# A pose whose position standard deviation exceeds this fraction of its distance to the
# luminaire is "uncertain": the reprojection is then far from linear over the error ellipsoid,
# and at 4 px the poses past it include every one more than 5 times the Cramer-Rao bound off.
MAX_RELATIVE_DEVIATION = 0.1

# The starts a scene's refinements begin from: both planar branches, absolute orientation, V-P4L.
STARTS = 4
# A scene's record between its refinements, in the `soa` layout (field f of slot i at
# f * stride + i): one slot for a single call, one per lane in `lockstep`, whose lanes keep
# their own fields after these. The distinct minima its refinements reached, how many of its
# starts `next_start` has taken, and where its starts are: in a block (`block_starts`), which
# the record does not copy.
_FOUND_ROTATION = 0  # 9 per minimum
_FOUND_POSITION = 9 * STARTS  # 3 per minimum
_FOUND_COST = 12 * STARTS
_FOUND_UPPER = 13 * STARTS  # 21 per minimum: J^T J as `normal_equations` gives it
_FOUND_COUNT = 34 * STARTS
_TAKEN = _FOUND_COUNT + 1
# The scene's starts are field f of them at f * BLOCK + this, in the array of blocks given.
_STARTS_AT = _TAKEN + 1
SCENE_FIELDS = _STARTS_AT + 1
# A block of BLOCK scenes whose starts `block_starts` computes at once, in `soa` records (field
# f of scene b at f * BLOCK + b); an array of blocks places block r's scene b at
# r * BLOCK_FIELDS * BLOCK + b. A scene's starts, +inf the cost of one that is unusable, and
# `start_order`.
BLOCK = 32
_START_ROTATION = 0  # 9 per start
_START_POSITION = 9 * STARTS  # 3 per start
_START_COST = 12 * STARTS
_START_ORDER = 13 * STARTS
START_FIELDS = 14 * STARTS


@functools.lru_cache(maxsize=16)
def chi_square_2dof(probability: float) -> float:
    """The quantile of the chi-square law with 2 degrees of freedom (8 residuals - 6 parameters):
    P(X > q) = `probability` gives q = -2 ln(probability)."""
    return -2.0 * math.log(probability)


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def rows9(rotation):
    """A (3, 3) array as the 9-tuple of its rows."""
    return (rotation[0, 0], rotation[0, 1], rotation[0, 2], rotation[1, 0], rotation[1, 1], rotation[1, 2],
            rotation[2, 0], rotation[2, 1], rotation[2, 2])


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def project_vertex(q, t, w0, w1, w2, u, v, fx, fy, cx, cy, d, distorted):
    """One vertex (w0, w1, w2) in the world, observed at pixel (u, v), for the pose with
    world_from_camera `q` (9-tuple, rows) and position `t`: (in front, residual u, residual v,
    x, y, 1/z, Pw - t). Pc = R^T (Pw - t)."""
    o0, o1, o2 = w0 - t[0], w1 - t[1], w2 - t[2]
    p0 = q[0] * o0 + q[3] * o1 + q[6] * o2
    p1 = q[1] * o0 + q[4] * o1 + q[7] * o2
    p2 = q[2] * o0 + q[5] * o1 + q[8] * o2
    front = p2 > 0.0
    iz = 1.0 / p2 if front else 0.0
    x, y = p0 * iz, p1 * iz
    xd, yd = distort(x, y, d) if distorted else (x, y)
    return front, fx * xd + cx - u, fy * yd + cy - v, x, y, iz, o0, o1, o2


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def vertex_rows(q, x, y, iz, o0, o1, o2, fx, fy, d, distorted):
    """The two Jacobian rows (6-tuples, d(u, v)/d(omega, t)) of `project_vertex`'s vertex:
    dPc/domega = R^T [Pw - t]x, dPc/dt = -R^T."""
    jxx, jxy, jyx, jyy = distort_jacobian(x, y, d) if distorted else (1.0, 0.0, 0.0, 1.0)
    # A = d(u, v)/dPc = diag(fx, fy) J_dist [[1/z, 0, -x/z], [0, 1/z, -y/z]].
    a00, a01 = fx * jxx * iz, fx * jxy * iz
    a02 = -(a00 * x + a01 * y)
    a10, a11 = fy * jyx * iz, fy * jyy * iz
    a12 = -(a10 * x + a11 * y)
    return _jacobian_row(a00, a01, a02, q, o0, o1, o2), _jacobian_row(a10, a11, a12, q, o0, o1, o2)


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def evaluate(rotation, position, vertices_world, points, fx, fy, cx, cy, d, distorted, jacobian, residual):
    """Residuals (8,) pixels, projected minus observed, u then v per vertex, and their Jacobian
    (8, 6) with respect to (omega, t); `distorted` is False for an ideal pinhole, which skips the
    lens model. Returns (sum of squares, all vertices in front); `pose_cost` is its sum of
    squares alone."""
    q = rows9(rotation)
    cost = 0.0
    for i in range(4):
        front, ru, rv, x, y, iz, o0, o1, o2 = project_vertex(
            q, position, vertices_world[i, 0], vertices_world[i, 1], vertices_world[i, 2], points[i, 0], points[i, 1],
            fx, fy, cx, cy, d, distorted)
        if not front:
            return np.inf, False
        residual[2 * i], residual[2 * i + 1] = ru, rv
        cost += ru * ru + rv * rv
        row_u, row_v = vertex_rows(q, x, y, iz, o0, o1, o2, fx, fy, d, distorted)
        for k in range(6):
            jacobian[2 * i, k], jacobian[2 * i + 1, k] = row_u[k], row_v[k]
    return cost, True


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def _jacobian_row(c0, c1, c2, q, o0, o1, o2):
    """One Jacobian row from one row (c0, c1, c2) of A: b = A R^T; rotation columns b x (Pw - t),
    position -b."""
    b0 = c0 * q[0] + c1 * q[1] + c2 * q[2]
    b1 = c0 * q[3] + c1 * q[4] + c2 * q[5]
    b2 = c0 * q[6] + c1 * q[7] + c2 * q[8]
    return b1 * o2 - b2 * o1, b2 * o0 - b0 * o2, b0 * o1 - b1 * o0, -b0, -b1, -b2


NO_NORMAL = (0.0,) * 21
_NO_ROTATION, _NO_POSITION, _NO_INVERSE = (math.nan,) * 9, (math.nan,) * 3, (math.nan,) * 21


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def accumulate(upper, gradient, row, r):
    """`normal_equations`' tuples with one more row (6-tuple) of J and its residual r."""
    (h00, h01, h02, h03, h04, h05, h11, h12, h13, h14, h15, h22, h23, h24, h25, h33, h34, h35, h44, h45, h55) = upper
    g0, g1, g2, g3, g4, g5 = gradient
    a0, a1, a2, a3, a4, a5 = row
    return ((h00 + a0 * a0, h01 + a0 * a1, h02 + a0 * a2, h03 + a0 * a3, h04 + a0 * a4, h05 + a0 * a5,
             h11 + a1 * a1, h12 + a1 * a2, h13 + a1 * a3, h14 + a1 * a4, h15 + a1 * a5,
             h22 + a2 * a2, h23 + a2 * a3, h24 + a2 * a4, h25 + a2 * a5,
             h33 + a3 * a3, h34 + a3 * a4, h35 + a3 * a5, h44 + a4 * a4, h45 + a4 * a5, h55 + a5 * a5),
            (g0 + a0 * r, g1 + a1 * r, g2 + a2 * r, g3 + a3 * r, g4 + a4 * r, g5 + a5 * r))


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def normal_equations(jacobian, residual):
    """J^T J as its upper triangle row by row, a 21-tuple (h00, h01, ..., h05, h11, ..., h55),
    and J^T r, a 6-tuple. Tuples rather than arrays: in a refinement they stay in registers,
    and the damped solves that follow (`damped_step`) take half the time they took on arrays."""
    upper, gradient = NO_NORMAL, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(8):
        upper, gradient = accumulate(upper, gradient, (jacobian[k, 0], jacobian[k, 1], jacobian[k, 2], jacobian[k, 3],
                                                       jacobian[k, 4], jacobian[k, 5]), residual[k])
    return upper, gradient



@njit(cache=True, inline="always", error_model="numpy")
def put_upper(upper, scale, out, n):
    """out[n] = scale times the symmetric matrix given as `normal_equations`' 21-tuple, out (N, 6, 6)."""
    k = 0
    for a in range(6):
        for b in range(a, 6):
            out[n, a, b] = out[n, b, a] = scale * upper[k]
            k += 1


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def normal_matrix(jacobian, residual, hessian, gradient):
    """J^T J (6, 6) and J^T r (6,) into arrays."""
    upper, g = normal_equations(jacobian, residual)
    put_upper(upper, 1.0, hessian[np.newaxis], 0)
    for a in range(6):
        gradient[a] = g[a]


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def _ldlt_factor(h, scale, floor):
    """L D L^T of H + (scale - 1) diag(H) + floor I, H from `normal_equations`' 21-tuple, unrolled:
    (whether positive definite, (1/D_0..1/D_5, then L's strict lower triangle row by row)); the
    factor is meaningless unless positive definite. t_ij below is L_ij D_j, so that six
    divisions do. No branch: the lane engine (`lockstep`) runs it on several scenes at once."""
    (h00, h01, h02, h03, h04, h05, h11, h12, h13, h14, h15, h22, h23, h24, h25, h33, h34, h35, h44, h45, h55) = h
    d0 = h00 * scale + floor
    i0 = 1.0 / d0
    l10, l20, l30, l40, l50 = h01 * i0, h02 * i0, h03 * i0, h04 * i0, h05 * i0
    d1 = h11 * scale + floor - l10 * h01
    i1 = 1.0 / d1
    t21, t31, t41, t51 = h12 - l20 * h01, h13 - l30 * h01, h14 - l40 * h01, h15 - l50 * h01
    l21, l31, l41, l51 = t21 * i1, t31 * i1, t41 * i1, t51 * i1
    d2 = h22 * scale + floor - l20 * h02 - l21 * t21
    i2 = 1.0 / d2
    t32, t42, t52 = h23 - l30 * h02 - l31 * t21, h24 - l40 * h02 - l41 * t21, h25 - l50 * h02 - l51 * t21
    l32, l42, l52 = t32 * i2, t42 * i2, t52 * i2
    d3 = h33 * scale + floor - l30 * h03 - l31 * t31 - l32 * t32
    i3 = 1.0 / d3
    t43, t53 = h34 - l40 * h03 - l41 * t31 - l42 * t32, h35 - l50 * h03 - l51 * t31 - l52 * t32
    l43, l53 = t43 * i3, t53 * i3
    d4 = h44 * scale + floor - l40 * h04 - l41 * t41 - l42 * t42 - l43 * t43
    i4 = 1.0 / d4
    t54 = h45 - l50 * h04 - l51 * t41 - l52 * t42 - l53 * t43
    l54 = t54 * i4
    d5 = h55 * scale + floor - l50 * h05 - l51 * t51 - l52 * t52 - l53 * t53 - l54 * t54
    definite = (d0 > 0.0) & (d1 > 0.0) & (d2 > 0.0) & (d3 > 0.0) & (d4 > 0.0) & (d5 > 0.0)
    return definite, (i0, i1, i2, i3, i4, 1.0 / d5, l10, l20, l21, l30, l31, l32, l40, l41, l42, l43, l50, l51, l52,
                      l53, l54)


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def _ldlt_solve(f, g):
    """(L D L^T)^-1 g, a 6-tuple, from `_ldlt_factor`'s tuple."""
    i0, i1, i2, i3, i4, i5, l10, l20, l21, l30, l31, l32, l40, l41, l42, l43, l50, l51, l52, l53, l54 = f
    g0, g1, g2, g3, g4, g5 = g
    y1 = g1 - l10 * g0
    y2 = g2 - l20 * g0 - l21 * y1
    y3 = g3 - l30 * g0 - l31 * y1 - l32 * y2
    y4 = g4 - l40 * g0 - l41 * y1 - l42 * y2 - l43 * y3
    y5 = g5 - l50 * g0 - l51 * y1 - l52 * y2 - l53 * y3 - l54 * y4
    x5 = y5 * i5
    x4 = y4 * i4 - l54 * x5
    x3 = y3 * i3 - l43 * x4 - l53 * x5
    x2 = y2 * i2 - l32 * x3 - l42 * x4 - l52 * x5
    x1 = y1 * i1 - l21 * x2 - l31 * x3 - l41 * x4 - l51 * x5
    x0 = g0 * i0 - l10 * x1 - l20 * x2 - l30 * x3 - l40 * x4 - l50 * x5
    return x0, x1, x2, x3, x4, x5


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def _ldlt_inverse(f):
    """(L D L^T)^-1 from `_ldlt_factor`'s tuple, as `normal_equations`' 21-tuple: M^T D^-1 M
    with M = L^-1 (unit lower triangular, row by row), about 100 operations where six
    `_ldlt_solve`s take 250."""
    i0, i1, i2, i3, i4, i5, l10, l20, l21, l30, l31, l32, l40, l41, l42, l43, l50, l51, l52, l53, l54 = f
    m10 = -l10
    m21 = -l21
    m20 = -(l20 + l21 * m10)
    m32 = -l32
    m31 = -(l31 + l32 * m21)
    m30 = -(l30 + l31 * m10 + l32 * m20)
    m43 = -l43
    m42 = -(l42 + l43 * m32)
    m41 = -(l41 + l42 * m21 + l43 * m31)
    m40 = -(l40 + l41 * m10 + l42 * m20 + l43 * m30)
    m54 = -l54
    m53 = -(l53 + l54 * m43)
    m52 = -(l52 + l53 * m32 + l54 * m42)
    m51 = -(l51 + l52 * m21 + l53 * m31 + l54 * m41)
    m50 = -(l50 + l51 * m10 + l52 * m20 + l53 * m30 + l54 * m40)
    # Row k of M scaled by 1 / D_k: entry (a, b) of the inverse is sum over k >= b of M_ka w_kb.
    w10, w20, w21, w30, w31, w32 = m10 * i1, m20 * i2, m21 * i2, m30 * i3, m31 * i3, m32 * i3
    w40, w41, w42, w43 = m40 * i4, m41 * i4, m42 * i4, m43 * i4
    w50, w51, w52, w53, w54 = m50 * i5, m51 * i5, m52 * i5, m53 * i5, m54 * i5
    return (i0 + m10 * w10 + m20 * w20 + m30 * w30 + m40 * w40 + m50 * w50,
            w10 + m20 * w21 + m30 * w31 + m40 * w41 + m50 * w51,
            w20 + m30 * w32 + m40 * w42 + m50 * w52,
            w30 + m40 * w43 + m50 * w53,
            w40 + m50 * w54,
            w50,
            i1 + m21 * w21 + m31 * w31 + m41 * w41 + m51 * w51,
            w21 + m31 * w32 + m41 * w42 + m51 * w52,
            w31 + m41 * w43 + m51 * w53,
            w41 + m51 * w54,
            w51,
            i2 + m32 * w32 + m42 * w42 + m52 * w52,
            w32 + m42 * w43 + m52 * w53,
            w42 + m52 * w54,
            w52,
            i3 + m43 * w43 + m53 * w53,
            w43 + m53 * w54,
            w53,
            i4 + m54 * w54,
            w54,
            i5)


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def damped_step(h, g, scale):
    """x = (H + (scale - 1) diag(H))^-1 g from `normal_equations`' H (21-tuple) and g (6-tuple),
    and whether the damped matrix is positive definite (x is meaningless unless it is)."""
    solved, factor = _ldlt_factor(h, scale, 1e-300)
    return solved, _ldlt_solve(factor, g)


@njit(cache=True, inline="always", error_model="numpy")
def upper_of(hessian):
    """The symmetric (6, 6) array `hessian` as `normal_equations`' 21-tuple; `put_upper` reversed."""
    return (hessian[0, 0], hessian[0, 1], hessian[0, 2], hessian[0, 3], hessian[0, 4], hessian[0, 5], hessian[1, 1],
            hessian[1, 2], hessian[1, 3], hessian[1, 4], hessian[1, 5], hessian[2, 2], hessian[2, 3], hessian[2, 4],
            hessian[2, 5], hessian[3, 3], hessian[3, 4], hessian[3, 5], hessian[4, 4], hessian[4, 5], hessian[5, 5])


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def normal_inverse(upper):
    """H^-1 for the normal matrix H = J^T J, both as `normal_equations`' 21-tuple, and whether H
    is positive definite (NaN when it is not)."""
    solved, factor = _ldlt_factor(upper, 1.0, 0.0)
    return solved, _ldlt_inverse(factor) if solved else _NO_INVERSE


@njit(cache=True, fastmath=FAST, error_model="numpy")
def inverse_normal(hessian, scale, out) -> bool:
    """out = scale * hessian^-1 for the (6, 6) normal matrix J^T J; False and NaN when it is
    singular."""
    solved, inverse = normal_inverse(upper_of(hessian))
    put_upper(inverse, scale, out[np.newaxis], 0)
    return solved


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def left_rotation(omega0, omega1, omega2):
    """C(omega) (9-tuple, rows), the rotation about omega by 2 atan(|omega| / 2), from the unit
    quaternion along (1, omega / 2). It agrees with exp([omega]x) to second order, which is all
    a retraction for the refinement needs (its minima do not depend on it), and takes no
    trigonometric function."""
    h0, h1, h2 = 0.5 * omega0, 0.5 * omega1, 0.5 * omega2
    scale = 2.0 / (1.0 + h0 * h0 + h1 * h1 + h2 * h2)
    e01, e10 = scale * (h0 * h1 - h2), scale * (h0 * h1 + h2)
    e02, e20 = scale * (h0 * h2 + h1), scale * (h0 * h2 - h1)
    e12, e21 = scale * (h1 * h2 - h0), scale * (h1 * h2 + h0)
    return (1.0 - scale * (h1 * h1 + h2 * h2), e01, e02, e10, 1.0 - scale * (h0 * h0 + h2 * h2), e12, e20, e21,
            1.0 - scale * (h0 * h0 + h1 * h1))


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def multiply9(e, q):
    """e @ q for two 9-tuples (rows)."""
    return (e[0] * q[0] + e[1] * q[3] + e[2] * q[6], e[0] * q[1] + e[1] * q[4] + e[2] * q[7],
            e[0] * q[2] + e[1] * q[5] + e[2] * q[8], e[3] * q[0] + e[4] * q[3] + e[5] * q[6],
            e[3] * q[1] + e[4] * q[4] + e[5] * q[7], e[3] * q[2] + e[4] * q[5] + e[5] * q[8],
            e[6] * q[0] + e[7] * q[3] + e[8] * q[6], e[6] * q[1] + e[7] * q[4] + e[8] * q[7],
            e[6] * q[2] + e[7] * q[5] + e[8] * q[8])


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def rotate_left(omega0, omega1, omega2, rotation, out):
    """out = C(omega) @ rotation, C from `left_rotation`."""
    product = multiply9(left_rotation(omega0, omega1, omega2), rows9(rotation))
    for i in range(3):
        for j in range(3):
            out[i, j] = product[3 * i + j]


@njit(cache=True, error_model="numpy")
def workspace():
    """The scratch arrays of `refine`, made once per batch (a refinement allocates nothing):
    jacobian, residual, their trial copies, the trial pose and the current pose. Views of a
    few arrays: an index gives a view for free, where a reshape in compiled code costs about
    45 ns."""
    jacobians, residuals = np.empty((2, 8, 6)), np.empty((2, 8))
    rotations, vectors3 = np.empty((2, 3, 3)), np.empty((2, 3))
    return (jacobians[0], residuals[0], jacobians[1], residuals[1], rotations[0], vectors3[0], rotations[1],
            vectors3[1])


@njit(cache=True, inline="always", error_model="numpy")
def _copy_pose(rotation, position, rotation_out, position_out):
    for i in range(3):
        position_out[i] = position[i]
        for j in range(3):
            rotation_out[i, j] = rotation[i, j]


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def model_decrease(upper, gradient, step):
    """The two terms of the damped model's decrease g^T (H + D)^-1 g + step^T D step, for
    H = `upper` (21-tuple) and D its damped diagonal: (g^T step, step^T diag(H) step)."""
    # Unrolled: indexing a tuple by a loop variable would stop `lockstep`'s vectorisation.
    predicted = (gradient[0] * step[0] + gradient[1] * step[1] + gradient[2] * step[2] + gradient[3] * step[3]
                 + gradient[4] * step[4] + gradient[5] * step[5])
    damping_term = (upper[0] * step[0] * step[0] + upper[6] * step[1] * step[1] + upper[11] * step[2] * step[2]
                    + upper[15] * step[3] * step[3] + upper[18] * step[4] * step[4] + upper[20] * step[5] * step[5])
    return predicted, damping_term


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def damping_kept(damping, cost, trial_cost, predicted, damping_term):
    """Nielsen's rule after an accepted step: the damping shrinks by up to 3 as the gain ratio
    nears 1 (the growth factor starts again at 2)."""
    ratio = (cost - trial_cost) / (predicted + damping * damping_term)
    excess = 2.0 * ratio - 1.0
    return max(damping * max(1.0 / 3.0, 1.0 - excess * excess * excess), DAMPING_FLOOR)


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def damping_raised(damping, growth):
    """Nielsen's rule after a rejected step: (damping, growth), both growing geometrically."""
    return max(damping * growth, DAMPING_REJECTED), 2.0 * growth


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def attempt(upper, gradient, damping, cost, implausible):
    """One attempt at a pose with sum of squares `cost`, normal matrix `upper` and gradient:
    (whether the damped matrix is positive definite, the damped step, the model's decrease terms
    (`model_decrease`), and whether the pose is a minimum: below rounding, the model's first
    term says so; more loosely for a sum of squares above `implausible`). The step and the rest
    are meaningless unless the first is true."""
    solved, step = damped_step(upper, gradient, 1.0 + damping)
    predicted, damping_term = model_decrease(upper, gradient, step)
    tolerance = CONVERGED_IMPLAUSIBLE if cost > implausible else CONVERGED
    return solved, step, predicted, damping_term, solved & (predicted <= tolerance * cost)


@njit(cache=True, inline="always", fastmath=FAST, error_model="numpy")
def screened_out(cost, predicted, damping, damping_term, screen):
    """Whether a start with sum of squares `cost`, whose first attempt solved its damped step
    with the decrease terms given (`attempt`), is not to be refined (SCREEN; `screen` is
    `screen_cost`'s)."""
    # The model's decrease at the damped step: g^T step + damping step^T diag(J^T J) step.
    decrease = predicted + damping * damping_term
    return (decrease <= SCREEN_DECREASE * cost) & (cost - decrease > screen)


@njit(cache=True, fastmath=FAST, error_model="numpy")
def refine(rotation, position, vertices_world, points, fx, fy, cx, cy, d, distorted, work, scene, implausible,
           screen, centre):
    """Levenberg-Marquardt from (rotation, position), in place. Returns the final sum of squared
    residuals, +inf if the start has a vertex behind the camera, is not finite or is screened out
    (`screened_out`; `screen` is `screen_cost`'s), -1 when the refinement entered the quadratic
    basin of the first minimum found (in the one-slot scene record `scene`): it stops there
    rather than converge again to a known minimum. Minima whose sum of squares exceeds
    `implausible` are located more loosely. Returns with it the normal matrix J^T J at the final
    pose, as `normal_equations`' 21-tuple (zeros after +inf or -1)."""
    jacobian, residual, trial_jacobian, trial_residual, trial_rotation, trial_position = work[:6]
    known_count = found_count(scene, 0, 1)
    cost, front = evaluate(rotation, position, vertices_world, points, fx, fy, cx, cy, d, distorted, jacobian, residual)
    if not front or not math.isfinite(cost):
        return np.inf, NO_NORMAL
    # Nielsen's damping rule: relative (Marquardt) damping that shrinks after a good step and
    # grows geometrically after each rejected one, kept from one iteration to the next.
    damping, growth = DAMPING_START, 2.0
    upper, gradient = normal_equations(jacobian, residual)
    fresh = True
    for iteration in range(MAX_ITERATIONS):
        if cost < EXACT_COST:
            break
        if not fresh:
            upper, gradient = normal_equations(jacobian, residual)
            fresh = True
        accepted = converged = False
        for tried in range(ATTEMPTS):
            solved, step, predicted, damping_term, converged = attempt(upper, gradient, damping, cost, implausible)
            if not solved:
                damping, growth = damping_raised(damping, growth)
                continue
            if converged:
                break
            if iteration == 0 and tried == 0 and screened_out(cost, predicted, damping, damping_term, screen):
                return np.inf, NO_NORMAL
            rotate_left(-step[0], -step[1], -step[2], rotation, trial_rotation)
            for k in range(3):
                trial_position[k] = position[k] - step[3 + k]
            trial_cost, trial_front = evaluate(trial_rotation, trial_position, vertices_world, points,
                                               fx, fy, cx, cy, d, distorted, trial_jacobian, trial_residual)
            if trial_front and trial_cost < cost:
                damping, growth = damping_kept(damping, cost, trial_cost, predicted, damping_term), 2.0
                accepted = True
                break
            damping, growth = damping_raised(damping, growth)
        if converged or not accepted:
            break
        _copy_pose(trial_rotation, trial_position, rotation, position)
        jacobian, trial_jacobian = trial_jacobian, jacobian
        residual, trial_residual = trial_residual, residual
        cost = trial_cost
        fresh = False
        # The first minimum's basin only: the later minima are mostly the other planar branch's,
        # and of 5,774 refinements that entered a known minimum's basin (20,000 scenes, 40 cm, 20
        # degrees, 2 px), 6 entered another's.
        if known_count > 0 and known_basin(scene, 0, 1, 0, cost, rows9(rotation), (position[0], position[1],
                                                                                   position[2]), centre):
            return -1.0, NO_NORMAL
    if not fresh:
        upper, gradient = normal_equations(jacobian, residual)
    return cost, upper


@njit(cache=True, inline="always", error_model="numpy")
def _distinct(q_a, t_a, q_b, t_b, position_tolerance):
    """Whether two poses (9-tuple rotations, 3-tuple positions) differ by more than
    _SAME_ROTATION or `position_tolerance` (metres): the rotation between them turns by more
    than _SAME_ROTATION exactly when its trace is below _SAME_TRACE."""
    trace = 0.0
    for i in range(9):
        trace += q_a[i] * q_b[i]
    gap = math.sqrt((t_a[0] - t_b[0]) ** 2 + (t_a[1] - t_b[1]) ** 2 + (t_a[2] - t_b[2]) ** 2)
    return not trace >= _SAME_TRACE or gap > position_tolerance


@njit(cache=True, inline="always", error_model="numpy")
def _rows_dot(a, i, b, j):
    """Entry (i, j) of a b^T, for two 9-tuples (rows)."""
    return a[3 * i] * b[3 * j] + a[3 * i + 1] * b[3 * j + 1] + a[3 * i + 2] * b[3 * j + 2]


@njit(cache=True, inline="always", error_model="numpy")
def _near(t, known_t, centre):
    """Whether position t is within a known minimum's position `known_t` by _BASIN_POSITION of
    that minimum's distance to the luminaire's `centre`."""
    offset3, offset4, offset5 = t[0] - known_t[0], t[1] - known_t[1], t[2] - known_t[2]
    distance2 = (known_t[0] - centre[0]) ** 2 + (known_t[1] - centre[1]) ** 2 + (known_t[2] - centre[2]) ** 2
    return offset3 * offset3 + offset4 * offset4 + offset5 * offset5 <= _BASIN_POSITION ** 2 * distance2


@njit(cache=True, inline="always", error_model="numpy")
def _fits(cost, q, t, known_q, known_t, known_cost, known_upper):
    """Whether `cost` is a known minimum's plus the Gauss-Newton quadratic form (`known_upper`,
    `normal_equations`' 21-tuple) of the pose's offset from it, to _BASIN_FIT, with the rotation
    within _BASIN_ROTATION of the minimum's."""
    # The trace of M = q known_q^T is 1 + 2 cos(angle between them).
    trace = _rows_dot(q, 0, known_q, 0) + _rows_dot(q, 1, known_q, 1) + _rows_dot(q, 2, known_q, 2)
    # The rotation offset as 2 tan(angle / 2) along the axis, 2 vee(M - M^T) / (1 + trace): the
    # rotation vector to within 0.1 % inside the basin, and free of trigonometric functions.
    factor = 2.0 / (1.0 + trace) if trace >= _BASIN_TRACE else 0.0
    o = (factor * (_rows_dot(q, 2, known_q, 1) - _rows_dot(q, 1, known_q, 2)),
         factor * (_rows_dot(q, 0, known_q, 2) - _rows_dot(q, 2, known_q, 0)),
         factor * (_rows_dot(q, 1, known_q, 0) - _rows_dot(q, 0, known_q, 1)),
         t[0] - known_t[0], t[1] - known_t[1], t[2] - known_t[2])
    h = known_upper
    quadratic = (h[0] * o[0] * o[0] + h[6] * o[1] * o[1] + h[11] * o[2] * o[2] + h[15] * o[3] * o[3]
                 + h[18] * o[4] * o[4] + h[20] * o[5] * o[5]
                 + 2.0 * (o[0] * (h[1] * o[1] + h[2] * o[2] + h[3] * o[3] + h[4] * o[4] + h[5] * o[5])
                          + o[1] * (h[7] * o[2] + h[8] * o[3] + h[9] * o[4] + h[10] * o[5])
                          + o[2] * (h[12] * o[3] + h[13] * o[4] + h[14] * o[5])
                          + o[3] * (h[16] * o[4] + h[17] * o[5]) + o[4] * h[19] * o[5]))
    fits = abs(cost - known_cost - quadratic) <= _BASIN_FIT * quadratic + 1e-12 * (known_cost + quadratic)
    return (trace >= _BASIN_TRACE) & fits


@njit(cache=True, inline="always", error_model="numpy")
def in_basin(cost, q, t, known_q, known_t, known_cost, known_upper, centre):
    """Whether a pose (world_from_camera `q`, 9-tuple, and position `t`, with sum of squares
    `cost`) lies in a known minimum's quadratic basin: `_near` it and `_fits` its quadratic model.
    A refinement from there would only converge to that minimum again. No branch, for the lane
    engine (`lockstep`)."""
    return _near(t, known_t, centre) & _fits(cost, q, t, known_q, known_t, known_cost, known_upper)


@njit(cache=True, inline="always", error_model="numpy")
def found_count(scene, slot, stride):
    """How many minima the scene record in `slot` holds."""
    return int(scene[_FOUND_COUNT * stride + slot])


@njit(cache=True, inline="always", error_model="numpy")
def found_minimum(scene, slot, stride, k):
    """Minimum k of the scene record in `slot`: rotation (9-tuple), position, sum of squares
    and normal matrix (`normal_equations`' 21-tuple)."""
    return (soa.get9(scene, _FOUND_ROTATION + 9 * k, slot, stride),
            soa.get3(scene, _FOUND_POSITION + 3 * k, slot, stride), soa.get(scene, _FOUND_COST + k, slot, stride),
            soa.get21(scene, _FOUND_UPPER + 21 * k, slot, stride))


@njit(cache=True, inline="always", error_model="numpy")
def best_found(scene, slot, stride):
    """Which minimum of the scene record in `slot` has the least sum of squares (the first of
    equal ones); 0 when it has none."""
    best = 0
    for k in range(1, found_count(scene, slot, stride)):
        if scene[(_FOUND_COST + k) * stride + slot] < scene[(_FOUND_COST + best) * stride + slot]:
            best = k
    return best


@njit(cache=True, inline="always", error_model="numpy")
def screen_cost(scene, slot, stride, limit):
    """The model minimum past which the scene's next start is screened out (SCREEN): SCREEN
    times the larger of `limit` and its best minimum's sum of squares; +inf before its first
    minimum."""
    if found_count(scene, slot, stride) == 0:
        return np.inf
    return SCREEN * max(limit, scene[(_FOUND_COST + best_found(scene, slot, stride)) * stride + slot])


@njit(cache=True, inline="always", error_model="numpy")
def start_pose(starts, at, s):
    """Start s of the block scene at `at` (a scene record's `starts_at`): rotation (9-tuple)
    and position."""
    return soa.get9(starts, _START_ROTATION + 9 * s, at, BLOCK), soa.get3(starts, _START_POSITION + 3 * s, at, BLOCK)


@njit(cache=True, inline="always", error_model="numpy")
def put_start(starts, at, s, q, t, cost):
    """Start s of the block scene at `at`: pose q (9-tuple), t, and its sum of squares."""
    soa.put9(starts, _START_ROTATION + 9 * s, at, BLOCK, q)
    soa.put3(starts, _START_POSITION + 3 * s, at, BLOCK, t)
    starts[(_START_COST + s) * BLOCK + at] = cost


@njit(cache=True, inline="always", error_model="numpy")
def known_basin(scene, slot, stride, k, cost, q, t, centre):
    """`in_basin` for minimum k of the scene record in `slot`."""
    known_q, known_t, known_cost, known_upper = found_minimum(scene, slot, stride, k)
    return in_basin(cost, q, t, known_q, known_t, known_cost, known_upper, centre)


@njit(cache=True, error_model="numpy")
def put_scene(rotation, position, alternative_rotation, alternative_position, covariance, n, result, scale):
    """`settle`'s result into scene n of the outputs (N, 3, 3), (N, 3), (N, 3, 3), (N, 3) and
    (N, 6, 6), the covariance times `scale`."""
    _, _, q, t, alternative_q, alternative_t, inverse = result
    _put_output_pose(rotation, position, n, q, t)
    _put_output_pose(alternative_rotation, alternative_position, n, alternative_q, alternative_t)
    put_upper(inverse, scale, covariance, n)


# `settle`'s result for a scene without a pose.
NO_SCENE = (status.DEGENERATE, math.nan, _NO_ROTATION, _NO_POSITION, _NO_ROTATION, _NO_POSITION, _NO_INVERSE)


@njit(cache=True, fastmath=FAST, inline="always", error_model="numpy")
def _vertex_cost(sums, i, q, t, w, pixels, fx, fy, cx, cy, d, distorted):
    """`pose_cost`'s sums with vertex i added."""
    cost, front = sums
    ahead, ru, rv, _, _, _, _, _, _ = project_vertex(q, t, w[3 * i], w[3 * i + 1], w[3 * i + 2], pixels[2 * i],
                                                     pixels[2 * i + 1], fx, fy, cx, cy, d, distorted)
    return cost + (ru * ru + rv * rv), front & ahead


@njit(cache=True, fastmath=FAST, inline="always", error_model="numpy")
def pose_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted):
    """`evaluate`'s (sum of squares, all vertices in front) without derivatives, for the pose
    (q, t) as tuples, the world vertices `w` as a 12-tuple and their pixels as an 8-tuple.
    Unrolled and without a branch, for `lockstep`'s SIMD lanes."""
    sums = (0.0, True)
    sums = _vertex_cost(sums, 0, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    sums = _vertex_cost(sums, 1, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    sums = _vertex_cost(sums, 2, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    return _vertex_cost(sums, 3, q, t, w, pixels, fx, fy, cx, cy, d, distorted)


@njit(cache=True, fastmath=FAST, inline="always", error_model="numpy")
def start_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted):
    """A start's sum of squares (`pose_cost`), +inf for a start that is not finite or has a
    vertex behind the camera (a NaN in the pose gives a NaN sum)."""
    cost, front = pose_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    return cost if front & math.isfinite(cost) else np.inf


@njit(cache=True, inline="always", error_model="numpy")
def scene_pixels(points, n):
    """Scene n of `points` (N, 4, 2) as an 8-tuple, u then v of each vertex."""
    return (points[n, 0, 0], points[n, 0, 1], points[n, 1, 0], points[n, 1, 1], points[n, 2, 0], points[n, 2, 1],
            points[n, 3, 0], points[n, 3, 1])


@njit(cache=True, inline="always", error_model="numpy")
def start_order(costs):
    """Which start comes first, second, ... in the order of their sums of squares `costs` (a
    4-tuple), the first of equal ones first. No branch, for `block_starts`' SIMD loop: the
    order a scene's starts are refined in is fixed before its refinements, so that
    `next_start` need not search for it."""
    c0, c1, c2, c3 = costs
    # The ranks of starts 1..3: how many come before each.
    r1 = (c0 <= c1) + (c2 < c1) + (c3 < c1)
    r2 = (c0 <= c2) + (c1 <= c2) + (c3 < c2)
    r3 = (c0 <= c3) + (c1 <= c3) + (c2 <= c3)
    # The start of rank k: the one of starts 1..3 with that rank, else start 0.
    return ((r1 == 0) * 1 + (r2 == 0) * 2 + (r3 == 0) * 3, (r1 == 1) * 1 + (r2 == 1) * 2 + (r3 == 1) * 3,
            (r1 == 2) * 1 + (r2 == 2) * 2 + (r3 == 2) * 3, (r1 == 3) * 1 + (r2 == 3) * 2 + (r3 == 3) * 3)


@njit(cache=True, inline="always", error_model="numpy")
def start_costs(starts, at):
    """The sums of squares of the block scene at `at`'s four starts, as a 4-tuple."""
    return (starts[_START_COST * BLOCK + at], starts[(_START_COST + 1) * BLOCK + at],
            starts[(_START_COST + 2) * BLOCK + at], starts[(_START_COST + 3) * BLOCK + at])


@njit(cache=True, inline="always", error_model="numpy")
def put_order(starts, at, costs):
    """The block scene at `at`'s `start_order`, from its starts' sums of squares `costs`."""
    # Unrolled: indexing a tuple by a loop variable would stop `block_starts`' vectorisation.
    o0, o1, o2, o3 = start_order(costs)
    starts[_START_ORDER * BLOCK + at] = o0
    starts[(_START_ORDER + 1) * BLOCK + at] = o1
    starts[(_START_ORDER + 2) * BLOCK + at] = o2
    starts[(_START_ORDER + 3) * BLOCK + at] = o3


@njit(cache=True, inline="always", error_model="numpy")
def starts_at(scene, slot, stride):
    """Where the starts of the scene record in `slot` are: `start_pose`'s `at`."""
    return int(scene[_STARTS_AT * stride + slot])


@njit(cache=True, inline="always", error_model="numpy")
def put_starts_at(scene, slot, stride, at):
    """The starts of the scene record in `slot` are now those of the block scene at `at`."""
    scene[_STARTS_AT * stride + slot] = at


@njit(cache=True, inline="always", error_model="numpy")
def with_starts_at(scene, slot, stride, at):
    """The scene record in `slot` emptied of minima, with none of its starts taken, and its
    starts those of the block scene at `at`."""
    scene[_FOUND_COUNT * stride + slot] = 0.0
    scene[_TAKEN * stride + slot] = 0.0
    put_starts_at(scene, slot, stride, at)


@njit(cache=True, fastmath=FAST, error_model="numpy")
def given_starts(start_rotation, start_position, n, w, points, fx, fy, cx, cy, d, distorted, block, scene):
    """The starts given for scene n (start_rotation[n] (K, 3, 3), start_position[n] (K, 3),
    K <= STARTS), their `start_cost`s and `start_order` into scene 0 of `block`, and the
    one-slot scene record `scene` emptied of minima with those starts; w: the world vertices as
    a 12-tuple."""
    pixels = scene_pixels(points, n)
    for s in range(STARTS):
        k = min(s, start_rotation.shape[1] - 1)
        q = rows9(start_rotation[n, k])
        t = start_position[n, k, 0], start_position[n, k, 1], start_position[n, k, 2]
        cost = start_cost(q, t, w, pixels, fx, fy, cx, cy, d, distorted)
        put_start(block, 0, s, q, t, cost if s < start_rotation.shape[1] else np.inf)
    put_order(block, 0, start_costs(block, 0))
    with_starts_at(scene, 0, 1, 0)


@njit(cache=True, inline="always", error_model="numpy")
def next_start(scene, slot, stride, starts, centre):
    """The start of the scene record in `slot` to refine next (its starts in `starts`, an
    array of blocks): the next one in their `start_order` that is usable and not already in a
    found minimum's quadratic basin; -1 when none is left. Marks it taken."""
    count = found_count(scene, slot, stride)
    at = starts_at(scene, slot, stride)
    for taken in range(int(scene[_TAKEN * stride + slot]), STARTS):
        s = int(starts[(_START_ORDER + taken) * BLOCK + at])
        cost = starts[(_START_COST + s) * BLOCK + at]
        if not cost < np.inf:
            break
        t = soa.get3(starts, _START_POSITION + 3 * s, at, BLOCK)
        known = False
        for k in range(count):
            # `known_basin` in its two parts: the minimum's rotation and normal matrix are read
            # only when the start is near it.
            known_t = soa.get3(scene, _FOUND_POSITION + 3 * k, slot, stride)
            if _near(t, known_t, centre):
                known_q, _, known_cost, known_upper = found_minimum(scene, slot, stride, k)
                known = _fits(cost, soa.get9(starts, _START_ROTATION + 9 * s, at, BLOCK), t, known_q, known_t,
                              known_cost, known_upper)
                if known:
                    break
        if not known:
            scene[_TAKEN * stride + slot] = taken + 1.0
            return s
    scene[_TAKEN * stride + slot] = STARTS
    return -1


@njit(cache=True, inline="always", error_model="numpy")
def record(scene, slot, stride, cost, q, t, upper, centre):
    """Keep a refinement's minimum (pose q, t as tuples, sum of squares `cost`, normal matrix
    `upper`) in the scene record in `slot`: a copy of a found one (to _SAME_ROTATION,
    _SAME_POSITION) only lowers its sum of squares."""
    count = found_count(scene, slot, stride)
    distance = math.sqrt((t[0] - centre[0]) ** 2 + (t[1] - centre[1]) ** 2 + (t[2] - centre[2]) ** 2)
    duplicate = -1
    for k in range(count):
        if not _distinct(q, t, soa.get9(scene, _FOUND_ROTATION + 9 * k, slot, stride),
                         soa.get3(scene, _FOUND_POSITION + 3 * k, slot, stride), _SAME_POSITION * distance):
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


@njit(cache=True, inline="always", error_model="numpy")
def _put_output_pose(rotation, position, n, q, t):
    for i in range(3):
        position[n, i] = t[i]
        for j in range(3):
            rotation[n, i, j] = q[3 * i + j]


@njit(cache=True, inline="always", error_model="numpy")
def settle(scene, slot, stride, limit):
    """The best minimum of the scene record in `slot`, and the runner-up when it makes the scene
    "ambiguous" (its sum of squares within `limit`, pixels^2): (status code ("inconsistent" when
    the best's sum of squares exceeds `limit`), the best's sum of squares, its rotation (9-tuple)
    and position, the alternative's (NaN unless "ambiguous"), and the inverse of the best's
    normal matrix as `normal_equations`' 21-tuple (`put_scene` writes it); `NO_SCENE` when no
    minimum was found."""
    count = found_count(scene, slot, stride)
    if count == 0:
        return NO_SCENE
    best, alternative = best_found(scene, slot, stride), -1
    for k in range(count):
        if k != best and (alternative < 0 or scene[(_FOUND_COST + k) * stride + slot]
                          < scene[(_FOUND_COST + alternative) * stride + slot]):
            alternative = k
    q, t, cost, upper = found_minimum(scene, slot, stride, best)
    definite, inverse = normal_inverse(upper)
    ambiguous = definite and alternative >= 0 and scene[(_FOUND_COST + alternative) * stride + slot] <= limit
    alternative_q, alternative_t = _NO_ROTATION, _NO_POSITION
    if ambiguous:
        alternative_q = soa.get9(scene, _FOUND_ROTATION + 9 * alternative, slot, stride)
        alternative_t = soa.get3(scene, _FOUND_POSITION + 3 * alternative, slot, stride)
    code = status.OK
    if not definite:
        code = status.DEGENERATE
    elif ambiguous:
        code = status.AMBIGUOUS
    elif cost > limit:
        code = status.INCONSISTENT
    return code, cost, q, t, alternative_q, alternative_t, inverse


@njit(cache=True, inline="always", error_model="numpy")
def refine_scene(scene, starts, vertices_world, centre, points, n, fx, fy, cx, cy, d, distorted, sigma, limit, work,
                 rotation, position, alternative_rotation, alternative_position, covariance):
    """Scene n: refine from each start of the one-slot scene record `scene` (its starts in the
    block `starts`) in the order of `next_start`, keep the distinct minima in front of the camera
    (`record`), and `settle` into scene n of the outputs (`put_scene`). Returns `settle`'s
    status code and sum of squares."""
    current_rotation, current_position = work[6], work[7]
    while True:
        s = next_start(scene, 0, 1, starts, centre)
        if s < 0:
            break
        q, t = start_pose(starts, starts_at(scene, 0, 1), s)
        for i in range(3):
            current_position[i] = t[i]
            for j in range(3):
                current_rotation[i, j] = q[3 * i + j]
        cost, upper = refine(current_rotation, current_position, vertices_world, points[n], fx, fy, cx, cy, d,
                             distorted, work, scene, IMPLAUSIBLE * limit, screen_cost(scene, 0, 1, limit), centre)
        if cost < np.inf and cost >= 0.0:
            record(scene, 0, 1, cost, rows9(current_rotation), (current_position[0], current_position[1],
                                                                current_position[2]), upper, centre)
    result = settle(scene, 0, 1, limit)
    put_scene(rotation, position, alternative_rotation, alternative_position, covariance, n, result, sigma * sigma)
    return result[0], result[1]


@njit(cache=True, inline="always", error_model="numpy")
def unpack_camera(camera):
    """fx, fy, cx, cy, the 12 coefficients and whether any is non-zero, from `Camera.parameters`."""
    d = camera[4:16]
    # Not `distorted = False` to start: the compiler would first type that as the literal False
    # and compile every kernel it reaches twice, once for the literal and once for any bool.
    distorted = d[0] != 0.0
    for k in range(1, 12):
        distorted = distorted or d[k] != 0.0
    return camera[0], camera[1], camera[2], camera[3], d, distorted


@njit(cache=True, error_model="numpy")
def _ml_batch(start_rotation, start_position, vertices_world, points, camera, sigma, limit, rotation, position,
              alternative_rotation, alternative_position, covariance, codes):
    fx, fy, cx, cy, d, distorted = unpack_camera(camera)
    work, scene, block = workspace(), np.empty(SCENE_FIELDS), empty_block()
    centre = centroid(rows4(vertices_world))
    w = world12(vertices_world)
    for n in range(start_rotation.shape[0]):
        given_starts(start_rotation, start_position, n, w, points, fx, fy, cx, cy, d, distorted, block, scene)
        codes[n], _ = refine_scene(scene, block, vertices_world, centre, points, n, fx, fy, cx, cy, d, distorted, sigma,
                                   limit, work, rotation, position, alternative_rotation, alternative_position,
                                   covariance)


def empty_outputs(n: int):
    """Rotation, position, alternative rotation and position, covariance and status codes for n scenes."""
    return (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 6, 6)),
            np.empty(n, dtype=np.int8))


def maximum_likelihood(starts, points, camera, vertices_world, sigma_px: float, probability: float):
    """Refine every scene from each start given and keep the best pose in front of the camera.

    starts: (rotations (N, K, 3, 3), positions (N, K, 3)), 1 <= K <= STARTS, NaN for a start a
    scene lacks.
    points: (N, 4, 2) pixels. A second, distinct minimum whose sum of squares is within the
    chi-square quantile (2 degrees of freedom, upper tail `probability`) at `sigma_px` makes the
    scene "ambiguous"; a best minimum beyond it makes it "inconsistent".
    Returns rotation, position, alternative rotation, alternative position, covariance
    (N, 6, 6), status codes (N,).
    """
    start_rotation, start_position = starts
    if not 1 <= start_rotation.shape[1] <= STARTS:
        raise ShapeError(f"starts: 1 to {STARTS} starts per scene, got {start_rotation.shape[1]}")
    outputs = empty_outputs(points.shape[0])
    sigma = float(sigma_px)
    _ml_batch(
        np.ascontiguousarray(start_rotation), np.ascontiguousarray(start_position), vertices_world,
        np.ascontiguousarray(points), camera.parameters, sigma, chi_square_2dof(probability) * sigma * sigma,
        *outputs,
    )
    return outputs



@njit(cache=True, inline="always", error_model="numpy")
def world12(vertices_world):
    """The world vertices (4, 3) as a 12-tuple, x, y, z of each."""
    return rows9(vertices_world[0:3]) + (vertices_world[3, 0], vertices_world[3, 1], vertices_world[3, 2])


@njit(cache=True, inline="always", error_model="numpy")
def unpack_luminaire(luminaire):
    """From `Luminaire.parameters`: the world vertices (4, 3), and what the starts need as a
    tuple of tuples (`starts_of`' geometry): the world vertices as four 3-tuples and their
    centre, the order normal, world_from_luminaire (rows), the vertices in the luminaire's own
    frame, the area, whether it is level, its up sign, and the projective map from the unit
    square to the luminaire's frame that `planar.planar_branches` takes."""
    vertices_world = luminaire[0:12].reshape(4, 3)
    vertices_luminaire = luminaire[24:32].reshape(4, 2)
    x = (vertices_luminaire[0, 0], vertices_luminaire[1, 0], vertices_luminaire[2, 0], vertices_luminaire[3, 0])
    y = (vertices_luminaire[0, 1], vertices_luminaire[1, 1], vertices_luminaire[2, 1], vertices_luminaire[3, 1])
    world_from_luminaire = luminaire[15:24].reshape(3, 3)
    world = rows4(vertices_world)
    return vertices_world, (world, centroid(world), (luminaire[12], luminaire[13], luminaire[14]),
                            (row(world_from_luminaire, 0), row(world_from_luminaire, 1), row(world_from_luminaire, 2)),
                            ((x[0], y[0]), (x[1], y[1]), (x[2], y[2]), (x[3], y[3])), luminaire[32],
                            luminaire[33] != 0.0, luminaire[34], adjugate(square_to_quad(x, y)))


@njit(cache=True, inline="always", error_model="numpy")
def ray(u, v, fx, fy, cx, cy, d, distorted):
    """The viewing ray (3-tuple, z = 1) of pixel (u, v)."""
    # The focal lengths' reciprocals, which the compiler computes once for a block's loop.
    x, y = (u - cx) * (1.0 / fx), (v - cy) * (1.0 / fy)
    if distorted:
        x, y = undistort(x, y, d)
    return x, y, 1.0


@njit(cache=True, inline="always", error_model="numpy")
def starts_of(rays, height, geometry):
    """Section III's reconstruction and the four starts of one scene from its rays (four
    3-tuples), camera height `height` (NaN when not given) and `unpack_luminaire`'s geometry:
    (reason, then rotation and position of both planar branches, of the absolute-orientation
    pose and of V-P4L, as 9- and 3-tuples; NaN for a start the scene lacks). V-P4L is the basic
    algorithm for a level luminaire, else V-P4L-DH 2D at `height` or, where that is NaN, at the
    absolute pose's height. Tuples in and out and no branch: `lockstep` runs it on several
    scenes at once."""
    (world, centre, order_normal_world, world_from_luminaire, vertices_luminaire, area, level, up,
     luminaire_from_square) = geometry
    reason, chirality, normal, vertices = reconstruct_scene(rays, area)
    _, branch_rotation, branch_position, other_rotation, other_position = planar_branches(
        rays, vertices_luminaire, luminaire_from_square, world_from_luminaire, centre)
    absolute_rotation, absolute_position = absolute_orientation(scale(normal, chirality), vertices, order_normal_world,
                                                                world)
    # `vp4l.basic_scene` or `vp4l.dh_plan_scene`, as one `plan_pose` from the third row either
    # estimates: written as a branch, the SIMD loop would compute both whole (measured: 47 cycles
    # a scene more in `block_starts`, 20,000 scenes at 20 degrees).
    dh_height = height if math.isfinite(height) else absolute_position[2]
    third_row = basic_row(normal, chirality, up) if level else dh_row(vertices, world, dh_height)
    vp4l_rotation, vp4l_position = plan_pose(third_row, vertices, world, height if level else dh_height)
    return (reason, branch_rotation, branch_position, other_rotation, other_position, absolute_rotation,
            absolute_position, vp4l_rotation, vp4l_position)


# The starts first (`put_start`, `start_pose`), then what `block_starts` computes them from.
_BLOCK_PIXELS = START_FIELDS  # 8: u, v of each vertex
_BLOCK_HEIGHT = _BLOCK_PIXELS + 8
_BLOCK_RAYS = _BLOCK_HEIGHT + 1  # 8: x, y of each vertex's ray (z = 1)
_BLOCK_REASON = _BLOCK_RAYS + 8
BLOCK_FIELDS = _BLOCK_REASON + 1


@njit(cache=True, inline="always", error_model="numpy")
def empty_block():
    return np.empty(BLOCK_FIELDS * BLOCK)


@njit(cache=True, inline="always", error_model="numpy")
def fill_block(block, points, heights, first):
    """The pixels and camera heights of scenes first.. of `points` (N, 4, 2) into a block, the
    last scene repeated past the end of the batch; heights: (N,) metres or NaN, or (0,)."""
    last = points.shape[0] - 1
    for b in range(BLOCK):
        n = min(first + b, last)
        for i in range(4):
            block[(_BLOCK_PIXELS + 2 * i) * BLOCK + b] = points[n, i, 0]
            block[(_BLOCK_PIXELS + 2 * i + 1) * BLOCK + b] = points[n, i, 1]
        block[_BLOCK_HEIGHT * BLOCK + b] = heights[n] if heights.shape[0] > 0 else np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _block_rays(block, b):
    """Block scene b's four rays (3-tuples), with their z of 1 a constant the compiler sees: the
    starts divide by it (`planar.planar_branches`, `camera_frame.reconstruct_scene`), and a
    division by a constant 1 is no division."""
    return ((block[_BLOCK_RAYS * BLOCK + b], block[(_BLOCK_RAYS + 1) * BLOCK + b], 1.0),
            (block[(_BLOCK_RAYS + 2) * BLOCK + b], block[(_BLOCK_RAYS + 3) * BLOCK + b], 1.0),
            (block[(_BLOCK_RAYS + 4) * BLOCK + b], block[(_BLOCK_RAYS + 5) * BLOCK + b], 1.0),
            (block[(_BLOCK_RAYS + 6) * BLOCK + b], block[(_BLOCK_RAYS + 7) * BLOCK + b], 1.0))


@njit(cache=True, error_model="numpy")
def block_starts(block, count, geometry, w, fx, fy, cx, cy, coefficients, distorted):
    """`starts_of` and `start_cost` for the first `count` scenes of a block at once (`fill_block`
    gave their pixels and heights): the rays from the pixels in a loop of its own (undistortion
    iterates), then the starts and their sums of squares in a loop with no branch, which the
    compiler runs in SIMD instructions. w: the world vertices as a 12-tuple; coefficients: the
    lens's 12 as a tuple. A single scene and a batch both take their starts from here, so the
    starts are compiled once."""
    for b in range(count):
        for i in range(4):
            r = ray(block[(_BLOCK_PIXELS + 2 * i) * BLOCK + b], block[(_BLOCK_PIXELS + 2 * i + 1) * BLOCK + b], fx, fy,
                    cx, cy, coefficients, distorted)
            block[(_BLOCK_RAYS + 2 * i) * BLOCK + b] = r[0]
            block[(_BLOCK_RAYS + 2 * i + 1) * BLOCK + b] = r[1]
    for b in range(count):
        rays = _block_rays(block, b)
        pixels = soa.get6(block, _BLOCK_PIXELS, b, BLOCK) + (soa.get(block, _BLOCK_PIXELS + 6, b, BLOCK),
                                                             soa.get(block, _BLOCK_PIXELS + 7, b, BLOCK))
        reason, q0, t0, q1, t1, q2, t2, q3, t3 = starts_of(rays, soa.get(block, _BLOCK_HEIGHT, b, BLOCK), geometry)
        block[_BLOCK_REASON * BLOCK + b] = reason
        costs = (start_cost(q0, t0, w, pixels, fx, fy, cx, cy, coefficients, distorted),
                 start_cost(q1, t1, w, pixels, fx, fy, cx, cy, coefficients, distorted),
                 start_cost(q2, t2, w, pixels, fx, fy, cx, cy, coefficients, distorted),
                 start_cost(q3, t3, w, pixels, fx, fy, cx, cy, coefficients, distorted))
        put_start(block, b, 0, q0, t0, costs[0])
        put_start(block, b, 1, q1, t1, costs[1])
        put_start(block, b, 2, q2, t2, costs[2])
        put_start(block, b, 3, q3, t3, costs[3])
        put_order(block, b, costs)
    for b in range(count):
        if edge_on(block[_BLOCK_REASON * BLOCK + b]):
            _triple_starts(block, b, w, geometry[1], fx, fy, cx, cy, coefficients, distorted)


# Vertex triples for P3P starts: each leaves one vertex out.
_TRIPLES = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))


@njit(cache=True, inline="always", error_model="numpy")
def _apart(q_a, t_a, q_b, t_b, centre):
    """Whether pose b lies outside the basin test's reach of pose a (`_near`, _BASIN_ROTATION):
    a second start that could only descend to the first's minimum is no second start."""
    trace = _rows_dot(q_a, 0, q_b, 0) + _rows_dot(q_a, 1, q_b, 1) + _rows_dot(q_a, 2, q_b, 2)
    return not (_near(t_b, t_a, centre) and trace >= _BASIN_TRACE)


@njit(cache=True, inline="always", error_model="numpy")
def _least_apart(q, t, rotation, position, costs, triples, count, triple, centre):
    """Of the first `count` poses (rotation (K, 3, 3), position (K, 3), their `costs`, and
    `triples` saying which triple each is of), the one of least cost that is `_apart` from
    pose q, t, among those of `triple` (all for -1); -1 for none."""
    least = -1
    for m in range(count):
        if (costs[m] < np.inf and (least < 0 or costs[m] < costs[least]) and (triple < 0 or triples[m] == triple)
                and _apart(q, t, rows9(rotation[m]), row(position, m), centre)):
            least = m
    return least


# Its own reference counting (`_nrt=True`): it allocates, and `lockstep._solve_lanes`, which
# calls it through `block_starts`, runs without.
@njit(cache=True, error_model="numpy", _nrt=True)
def _triple_starts(block, b, w, centre, fx, fy, cx, cy, coefficients, distorted):
    """Starts 2 and 3 of block scene b, which Section III leaves empty for a scene seen edge-on
    (`edge_on`), from P3P on each vertex triple (`p3p.poses`): the pose of least sum of squares
    over all four points (`start_cost`), and the least of the other solutions of its triple
    apart from it (`_apart`), else the least of all those apart from it. The planar branches
    alone can both put a vertex behind the camera on such a view, or lead a refinement at a high
    noise to the minimum at the luminaire's far end."""
    rays = _block_rays(block, b)
    pixels = soa.get6(block, _BLOCK_PIXELS, b, BLOCK) + (soa.get(block, _BLOCK_PIXELS + 6, b, BLOCK),
                                                         soa.get(block, _BLOCK_PIXELS + 7, b, BLOCK))
    world = ((w[0], w[1], w[2]), (w[3], w[4], w[5]), (w[6], w[7], w[8]), (w[9], w[10], w[11]))
    rotation, position = np.empty((4 * p3p.MAX_POSES, 3, 3)), np.empty((4 * p3p.MAX_POSES, 3))
    costs = np.full(4 * p3p.MAX_POSES, np.inf)
    # Which triple each pose is of.
    triples = np.empty(4 * p3p.MAX_POSES, np.int64)
    count = 0
    for index, triple in enumerate(_TRIPLES):
        i, j, k = triple
        found = p3p.poses((rays[i], rays[j], rays[k]), (world[i], world[j], world[k]), rotation[count:],
                          position[count:])
        for m in range(count, count + found):
            costs[m] = start_cost(rows9(rotation[m]), row(position, m), w, pixels, fx, fy, cx, cy, coefficients,
                                  distorted)
            triples[m] = index
        count += found
    best = np.argmin(costs[:count]) if count > 0 else 0
    if count == 0 or not costs[best] < np.inf:
        return
    q, t = rows9(rotation[best]), row(position, best)
    put_start(block, b, 2, q, t, costs[best])
    # The other solutions of the best pose's triple fit its three points as exactly: on an
    # edge-on view, one lies at each end of the luminaire, and the one that fits the fourth point
    # best can sit at the wrong end. The poses of the other triples near it are its copies.
    second = _least_apart(q, t, rotation, position, costs, triples, count, triples[best], centre)
    if second < 0:
        second = _least_apart(q, t, rotation, position, costs, triples, count, -1, centre)
    if second >= 0:
        put_start(block, b, 3, rows9(rotation[second]), row(position, second), costs[second])
    put_order(block, b, start_costs(block, b))


@njit(cache=True, inline="always", error_model="numpy")
def edge_on(reason):
    """Whether Section III failed only because the luminaire is seen near edge-on: a ray within
    0.1 degree of its plane, or an image quadrilateral so thin that noise made it non-convex.
    The points still fix the pose there: the homography gives the planar branches without
    Section III, and P3P its two other starts (`_triple_starts`)."""
    return (reason == REASON_HORIZON) | (reason == REASON_NON_CONVEX)


@njit(cache=True, inline="always", error_model="numpy")
def take_starts(starts, at, scene, slot, stride) -> bool:
    """The block scene at `at` (in `starts`, an array of blocks) into the scene record in
    `slot` (`with_starts_at`). False when the points admit no pose: Section III found two of
    them coincident or all collinear, or a point without a ray."""
    with_starts_at(scene, slot, stride, at)
    reason = starts[_BLOCK_REASON * BLOCK + at]
    return (reason == REASON_NONE) | edge_on(reason)


@njit(cache=True, inline="always", error_model="numpy")
def coefficient_tuple(d):
    """The lens's 12 coefficients as a tuple: what `block_starts` and `lockstep`'s lanes take
    (the compiler cannot tell that an array does not overlap the arrays they write)."""
    return (d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8], d[9], d[10], d[11])


@njit(cache=True, error_model="numpy")
def assessed(code, cost, points, position, covariance, n, centre, max_reprojection):
    """`settle`'s status for scene n with assessment.assess's rules (every minimum is finite
    and in front by construction), and the reprojection RMS, pixels."""
    rms = math.sqrt(0.25 * cost)
    diagonal = math.sqrt(max((points[n, 2, 0] - points[n, 0, 0]) ** 2 + (points[n, 2, 1] - points[n, 0, 1]) ** 2,
                             (points[n, 3, 0] - points[n, 1, 0]) ** 2 + (points[n, 3, 1] - points[n, 1, 1]) ** 2))
    if code == status.OK and not rms <= max_reprojection * diagonal:
        code = status.INCONSISTENT
    # The position's standard deviation (root of the covariance's position trace) over the
    # camera's distance to the luminaire's centre.
    spread = covariance[n, 3, 3] + covariance[n, 4, 4] + covariance[n, 5, 5]
    distance2 = ((position[n, 0] - centre[0]) ** 2 + (position[n, 1] - centre[1]) ** 2
                 + (position[n, 2] - centre[2]) ** 2)
    if code == status.OK and not math.sqrt(spread / distance2) <= MAX_RELATIVE_DEVIATION:
        code = status.UNCERTAIN
    return code, rms


@njit(cache=True, inline="always", error_model="numpy")
def scene_starts(points, height, geometry, vertices_world, fx, fy, cx, cy, d, distorted, block, scene) -> bool:
    """Scene 0 of `points` (1, 4, 2) pixels, camera height `height` (NaN when not given): its
    starts and their sums of squares into scene 0 of `block` by `block_starts` as a batch's,
    and the one-slot scene record `scene` emptied of minima with those starts; `geometry` and
    `vertices_world` from `unpack_luminaire`, the rest from `unpack_camera`. False when the
    points admit no pose (`take_starts`)."""
    fill_block(block, points, np.full(1, height), 0)
    # points.shape[0] (1), not a literal 1: a literal would compile a second `block_starts`.
    block_starts(block, points.shape[0], geometry, world12(vertices_world), fx, fy, cx, cy, coefficient_tuple(d),
                 distorted)
    return take_starts(block, 0, scene, 0, 1)


@njit(cache=True, error_model="numpy")
def _solve_one(points, camera, luminaire, height, sigma, limit, max_reprojection, poses, covariance):
    """Scene 0 of `points` (1, 4, 2): `scene_starts`, `refine_scene`, `assessed`; writes the pose
    and the alternative into poses (1, 8, 3), the covariance into (1, 6, 6), and returns (status
    code, reprojection RMS). A batch (`lockstep.solve_batch`) runs the same steps with its
    refinements in lockstep, and gives the same results to rounding."""
    rotation, position, alternative_rotation, alternative_position = (poses[:, 0:3], poses[:, 3], poses[:, 4:7],
                                                                      poses[:, 7])
    fx, fy, cx, cy, d, distorted = unpack_camera(camera)
    vertices_world, geometry = unpack_luminaire(luminaire)
    centre = geometry[1]
    work, scene, block = workspace(), np.empty(SCENE_FIELDS), empty_block()
    if not scene_starts(points, height, geometry, vertices_world, fx, fy, cx, cy, d, distorted, block, scene):
        put_scene(rotation, position, alternative_rotation, alternative_position, covariance, 0, NO_SCENE, 1.0)
        return status.DEGENERATE, np.nan
    code, cost = refine_scene(scene, block, vertices_world, centre, points, 0, fx, fy, cx, cy, d, distorted, sigma,
                              limit, work, rotation, position, alternative_rotation, alternative_position, covariance)
    return assessed(code, cost, points, position, covariance, 0, centre, max_reprojection)


def solve_one(points, camera, luminaire, height: float, sigma_px: float, probability: float, max_reprojection: float):
    """`lockstep.solve_batch` for one scene, points (1, 4, 2) pixels and camera height `height` (NaN when
    not given). Returns a `vp4l.SceneEstimate`; its rotation and position are read-only views of
    one (1, 8, 3) array that also holds the alternative pose: a single call makes two arrays for
    its results, where a batch of one makes seven."""
    poses, covariance = np.empty((1, 8, 3)), np.empty((1, 6, 6))
    sigma = float(sigma_px)
    code, rms = _solve_one(points, camera.parameters, luminaire.parameters, height, sigma,
                           chi_square_2dof(probability) * sigma * sigma, max_reprojection, poses, covariance)
    poses.setflags(write=False)
    if code == status.AMBIGUOUS:
        return SceneEstimate(poses[0, 0:3], poses[0, 3], code, covariance[0], poses[0, 4:7], poses[0, 7], rms)
    return SceneEstimate(poses[0, 0:3], poses[0, 3], code, covariance[0], None, None, rms)
