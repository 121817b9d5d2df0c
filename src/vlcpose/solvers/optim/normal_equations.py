"""The normal equations of a pose refinement, J^T J and J^T r over the six pose parameters, and
their solution by an L D L^T factorisation written out for 6 x 6.

A symmetric 6 x 6 matrix is held as its upper triangle row by row, a 21-tuple (h00, h01, ...,
h05, h11, ..., h55), and a 6-vector as a 6-tuple: in a refinement they stay in registers, and
the damped solves take half the time they took on arrays. The factorisation has no branch, so
that `lockstep` runs it on several scenes at once in SIMD instructions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import FAST, INLINED, INLINED_FAST

NO_NORMAL = (0.0,) * 21
NO_INVERSE = (math.nan,) * 21


@njit(**INLINED_FAST)
def accumulate(upper, gradient, row, r):
    """`normal_equations`' tuples with one more row (6-tuple) of J and its residual r."""
    (h00, h01, h02, h03, h04, h05, h11, h12, h13, h14, h15, h22, h23, h24, h25, h33, h34, h35, h44, h45, h55) = upper
    g0, g1, g2, g3, g4, g5 = gradient
    a0, a1, a2, a3, a4, a5 = row
    return (
        (
            h00 + a0 * a0,
            h01 + a0 * a1,
            h02 + a0 * a2,
            h03 + a0 * a3,
            h04 + a0 * a4,
            h05 + a0 * a5,
            h11 + a1 * a1,
            h12 + a1 * a2,
            h13 + a1 * a3,
            h14 + a1 * a4,
            h15 + a1 * a5,
            h22 + a2 * a2,
            h23 + a2 * a3,
            h24 + a2 * a4,
            h25 + a2 * a5,
            h33 + a3 * a3,
            h34 + a3 * a4,
            h35 + a3 * a5,
            h44 + a4 * a4,
            h45 + a4 * a5,
            h55 + a5 * a5,
        ),
        (g0 + a0 * r, g1 + a1 * r, g2 + a2 * r, g3 + a3 * r, g4 + a4 * r, g5 + a5 * r),
    )


@njit(**INLINED_FAST)
def accumulate_rotation(upper, gradient, row, r):
    """`accumulate` for a row (3-tuple) that depends on the rotation alone (its position
    columns are zero, as a prior on the orientation's): only the rotation block changes, in a
    fifth of `accumulate`'s operations."""
    (h00, h01, h02, h03, h04, h05, h11, h12, h13, h14, h15, h22, h23, h24, h25, h33, h34, h35, h44, h45, h55) = upper
    g0, g1, g2, g3, g4, g5 = gradient
    a0, a1, a2 = row
    return (
        (
            h00 + a0 * a0,
            h01 + a0 * a1,
            h02 + a0 * a2,
            h03,
            h04,
            h05,
            h11 + a1 * a1,
            h12 + a1 * a2,
            h13,
            h14,
            h15,
            h22 + a2 * a2,
            h23,
            h24,
            h25,
            h33,
            h34,
            h35,
            h44,
            h45,
            h55,
        ),
        (g0 + a0 * r, g1 + a1 * r, g2 + a2 * r, g3, g4, g5),
    )


@njit(**INLINED_FAST)
def normal_equations(jacobian, residual):
    """J^T J as its upper triangle row by row, a 21-tuple (h00, h01, ..., h05, h11, ..., h55),
    and J^T r, a 6-tuple, from jacobian (M, 6) and residual (M,)."""
    upper, gradient = NO_NORMAL, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(jacobian.shape[0]):
        upper, gradient = accumulate(
            upper,
            gradient,
            (jacobian[k, 0], jacobian[k, 1], jacobian[k, 2], jacobian[k, 3], jacobian[k, 4], jacobian[k, 5]),
            residual[k],
        )
    return upper, gradient


@njit(**INLINED)
def put_upper(upper, scale, out, n):
    """out[n] = scale times the symmetric matrix given as `normal_equations`' 21-tuple, out (N, 6, 6)."""
    k = 0
    for a in range(6):
        for b in range(a, 6):
            out[n, a, b] = out[n, b, a] = scale * upper[k]
            k += 1


@njit(**INLINED_FAST)
def normal_matrix(jacobian, residual, hessian, gradient):
    """J^T J (6, 6) and J^T r (6,) into arrays."""
    upper, g = normal_equations(jacobian, residual)
    put_upper(upper, 1.0, hessian[np.newaxis], 0)
    for a in range(6):
        gradient[a] = g[a]


@njit(**INLINED_FAST)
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
    return definite, (
        i0,
        i1,
        i2,
        i3,
        i4,
        1.0 / d5,
        l10,
        l20,
        l21,
        l30,
        l31,
        l32,
        l40,
        l41,
        l42,
        l43,
        l50,
        l51,
        l52,
        l53,
        l54,
    )


@njit(**INLINED_FAST)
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


@njit(**INLINED_FAST)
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
    return (
        i0 + m10 * w10 + m20 * w20 + m30 * w30 + m40 * w40 + m50 * w50,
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
        i5,
    )


@njit(**INLINED_FAST)
def damped_step(h, g, scale):
    """x = (H + (scale - 1) diag(H))^-1 g from `normal_equations`' H (21-tuple) and g (6-tuple),
    and whether the damped matrix is positive definite (x is meaningless unless it is)."""
    solved, factor = _ldlt_factor(h, scale, 1e-300)
    return solved, _ldlt_solve(factor, g)


@njit(**INLINED)
def upper_of(hessian):
    """The symmetric (6, 6) array `hessian` as `normal_equations`' 21-tuple; `put_upper` reversed."""
    return (
        hessian[0, 0],
        hessian[0, 1],
        hessian[0, 2],
        hessian[0, 3],
        hessian[0, 4],
        hessian[0, 5],
        hessian[1, 1],
        hessian[1, 2],
        hessian[1, 3],
        hessian[1, 4],
        hessian[1, 5],
        hessian[2, 2],
        hessian[2, 3],
        hessian[2, 4],
        hessian[2, 5],
        hessian[3, 3],
        hessian[3, 4],
        hessian[3, 5],
        hessian[4, 4],
        hessian[4, 5],
        hessian[5, 5],
    )


@njit(**INLINED_FAST)
def normal_inverse(upper):
    """H^-1 for the normal matrix H = J^T J, both as `normal_equations`' 21-tuple, and whether H
    is positive definite (NaN when it is not)."""
    solved, factor = _ldlt_factor(upper, 1.0, 0.0)
    return solved, _ldlt_inverse(factor) if solved else NO_INVERSE


@njit(cache=True, fastmath=FAST, error_model="numpy")
def inverse_normal(hessian, scale, out) -> bool:
    """out = scale * hessian^-1 for the (6, 6) normal matrix J^T J; False and NaN when it is
    singular."""
    solved, inverse = normal_inverse(upper_of(hessian))
    put_upper(inverse, scale, out[np.newaxis], 0)
    return solved
