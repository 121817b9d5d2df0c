"""The maximum-likelihood pose from K >= 3 known points (`vlcpose.solve_points`), for a batch of
scenes: the starts of a point set (`point_starts`), then a luminaire's steps, which take any K
(`ml.refine_scene`: the refinements by `refinement.refine`, the minima, the ambiguity and
consistency tests at the chi-square law of the 2m - 6 degrees of freedom of m points seen), and
`verdict.assessed_status`. A single scene is a batch of one: the same compiled code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ... import status
from ...jit.flags import INLINED
from .minima import NO_SCENE, SCENE_FIELDS, UNBOUNDED
from .ml import empty_outputs, put_scene, refine_scene, unpack_camera
from .point_starts import point_starts, seen_points
from .refinement import DEFAULT_TUNING, workspace
from .residuals import PRIOR_ROWS, prior_of
from .starts import BLOCK, START_FIELDS
from .verdict import NO_PRIORS, assessed_status, chi_square_quantile, pixel_cost, prior_dof

# The chi-square limit of three points, which have no degree of freedom left: every minimum fits
# them exactly, to rounding, so this allowance (pixels^2 at 1 px) only admits those; a second
# one makes the scene "ambiguous".
EXACT_FIT = 1e-12


def chi_square_limits(count: int, sigma_px: float, probability: float, extra_dof: int = 0) -> np.ndarray:
    """The sum of squares past which a fit of m points seen is implausible, pixels^2, for m =
    0..count: the chi-square quantile of 2m - 6 degrees of freedom (and `extra_dof`, a prior's)
    at upper tail `probability` times sigma_px^2 (`EXACT_FIT` times it for none; NaN below
    three points)."""
    limits = np.full(count + 1, np.nan)
    for m in range(3, count + 1):
        limits[m] = max(chi_square_quantile(probability, 2 * m - 6 + extra_dof), EXACT_FIT) * sigma_px * sigma_px
    return limits


@njit(**INLINED)
def _seen_extent(world, points, seen, count):
    """The centre of the seen points in the world (3-tuple) and the diagonal of their pixels'
    bounding box."""
    sx = sy = sz = 0.0
    u_low = v_low = np.inf
    u_high = v_high = -np.inf
    for k in range(count):
        i = seen[k]
        sx, sy, sz = sx + world[i, 0], sy + world[i, 1], sz + world[i, 2]
        u_low, u_high = min(u_low, points[i, 0]), max(u_high, points[i, 0])
        v_low, v_high = min(v_low, points[i, 1]), max(v_high, points[i, 1])
    scale = 1.0 / max(count, 1)
    return (sx * scale, sy * scale, sz * scale), math.sqrt((u_high - u_low) ** 2 + (v_high - v_low) ** 2)


@njit(cache=True, error_model="numpy")
def _solve_points(
    points,
    camera,
    world,
    priors,
    sigma,
    limits,
    max_reprojection,
    box,
    rotation,
    position,
    alternative_rotation,
    alternative_position,
    covariance,
    codes,
    rms,
    tuning,
):
    """Every scene of points (N, K, 2) pixels, world (K, 3) metres, with its gravity prior
    (`refinement.prior_of`) and the position's box (`minima.inside`), into row n of the
    outputs; limits: `chi_square_limits`."""
    fx, fy, cx, cy, d, distorted = unpack_camera(camera)
    work, scene = workspace(2 * world.shape[0] + PRIOR_ROWS), np.empty(SCENE_FIELDS)
    block = np.empty(START_FIELDS * BLOCK)
    for n in range(points.shape[0]):
        seen, count = seen_points(points[n])
        centre, diagonal = _seen_extent(world, points[n], seen, count)
        prior = prior_of(priors, n)
        if not point_starts(
            world, points[n], seen, count, fx, fy, cx, cy, d, distorted, centre, work, block, scene, prior
        ):
            put_scene(rotation, position, alternative_rotation, alternative_position, covariance, n, NO_SCENE, 1.0)
            codes[n], rms[n] = status.DEGENERATE, np.nan
            continue
        code, cost = refine_scene(
            scene,
            block,
            world,
            centre,
            points,
            n,
            fx,
            fy,
            cx,
            cy,
            d,
            distorted,
            sigma,
            limits[count],
            work,
            rotation,
            position,
            alternative_rotation,
            alternative_position,
            covariance,
            prior,
            box,
            tuning,
            False,
        )
        rms[n] = math.sqrt(pixel_cost(cost, rotation, n, prior) / count)
        codes[n] = assessed_status(code, rms[n], diagonal, position, covariance, n, centre, max_reprojection)


def solve_points(
    points,
    camera,
    world,
    sigma_px: float,
    probability: float,
    max_reprojection: float,
    priors=None,
    box=UNBOUNDED,
    options=None,
):
    """The maximum-likelihood pose of every scene (maximum a posteriori with `priors`, (N, 4) as
    `refinement.prior_of` reads them, None for none; a minimum outside `box` never wins, as in
    `minima.settle`): points (N, K, 2) pixels, NaN rows for points not seen; world (K, 3)
    metres; options: the refinement's tunables (`options.RefineOptions`; None for the defaults). Returns rotation
    (N, 3, 3), position (N, 3), alternative rotation and position (NaN unless "ambiguous"),
    covariance (N, 6, 6), status codes (N,) and the reprojection RMS (N,) pixels."""
    outputs = empty_outputs(points.shape[0]) + (np.empty(points.shape[0]),)
    sigma = float(sigma_px)
    # The same array types whatever was given, so that one compiled signature serves every call:
    # the world points read-only as a luminaire's vertices are (`ml._solve_one`), so that both
    # run one compiled `refinement.refine`.
    world = np.array(world, dtype=float)
    world.setflags(write=False)
    priors = NO_PRIORS if priors is None else priors
    _solve_points(
        np.require(points, float, ("C", "W")),
        camera.parameters,
        world,
        priors,
        sigma,
        chi_square_limits(world.shape[0], sigma, probability, prior_dof(priors)),
        float(max_reprojection),
        box,
        *outputs,
        DEFAULT_TUNING if options is None else options.kernel(),
    )
    return outputs
