"""The maximum-likelihood solver on a batch: `ml`'s refinements of many scenes in lockstep.

One refinement waits on itself: each Levenberg-Marquardt step needs the one before, and inside a
step the divisions of L D L^T and the back substitution wait on each other. `LANES` refinements
of different scenes have no such dependence, so `_step` advances all of them by one attempt in a
loop over lanes that the compiler turns into SIMD instructions; every lane does the same work
and keeps or drops its result by a mask. Between steps, `_solve_lanes` gives each lane that has
finished the next start of its scene or the next scene, with `ml.refine_scene`'s rules: a scene
stays on one lane from its first start to its status, so its refinements run in the same order,
with the same arithmetic, as a single call's (`ml.solve_one`).

The scenes' starts are computed the same way, `starts.BLOCK` scenes at a time
(`luminaire_starts.block_starts`): the functions behind `luminaire_starts.starts_of` have no
branch, so the loop over a block's scenes runs in SIMD instructions too. A lane reads its
scene's starts where they were computed, in a ring of _RING blocks, rather than copy them: the
few scenes still on a lane when their block's turn comes round again have theirs moved to the
ring's last block first, one place per lane.

The lanes earn their place: on one core they solve a batch faster than the plain loop over the
scenes calling `ml._solve_one` could on two (`benchmarks/bench_scheduler.py`;
docs/performance.md, "Behind the comments" 13).

The lanes' state is one flat array of `soa` records, field f of lane l at f * _STRIDE + l: with
_STRIDE a constant, the compiler sees that no lane's fields overlap another's. A lane's record
begins with its scene's record (`minima.SCENE_FIELDS`: its starts taken and the minima found),
which `_step` reads its known minima from, and goes on with the refinement's own fields.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit, types

from ... import status
from ...jit.flags import INLINED
from .lanes import (
    _BLOCK_SIZE,
    _COST,
    _FIELDS,
    _FINISHED,
    _IDLE,
    _PIXELS,
    _POSITION,
    _PRIOR,
    _RING,
    _ROTATION,
    _RUNNING,
    _SCREEN,
    _STARTING,
    _STATE,
    _STRIDE,
    _UPPER,
    LANES,
    _get3,
    _get9,
    _get21,
    _put3,
    _put9,
    _step,
)
from .luminaire_model import luminaire_geometry, world12
from .luminaire_starts import block_starts, fill_block, take_starts
from .minima import (
    NO_SCENE,
    UNBOUNDED,
    next_start,
    put_starts_at,
    record,
    screen_cost,
    settle,
    starts_at,
)
from .ml import camera_model, empty_outputs, put_scene
from .refinement import AT_IMPLAUSIBLE, AT_SCREEN, DEFAULT_TUNING
from .residuals import prior_of
from .starts import BLOCK, START_FIELDS, start_pose
from .verdict import NO_PRIORS, assessed, chi_square_quantile, prior_dof

# Each lane has a place in the ring's last block for its scene's moved starts (`_free_block`).
assert LANES <= BLOCK


@njit(**INLINED)
def _load(lanes, lane, ring, s, limit, screen):
    """Put start s of the lane's scene (its starts in `ring`) on the lane, _STARTING, with its
    `minima.screen_cost` (`screen` times the larger of `limit` and its best minimum)."""
    q, t = start_pose(ring, starts_at(lanes, lane, _STRIDE), s)
    _put9(lanes, _ROTATION, lane, q)
    _put3(lanes, _POSITION, lane, t)
    lanes[_SCREEN * _STRIDE + lane] = screen_cost(lanes, lane, _STRIDE, limit, screen)
    lanes[_STATE * _STRIDE + lane] = _STARTING


@njit(cache=True, error_model="numpy", _nrt=False)
def _free_block(ring, origin, lanes, scene):
    """Move the starts of the scenes on lanes whose starts are in the ring's block at `origin`
    to their lanes' places in the ring's last block, so that the block can take new scenes."""
    spare = _RING * _BLOCK_SIZE
    for lane in range(LANES):
        at = starts_at(lanes, lane, _STRIDE)
        if scene[lane] >= 0 and origin <= at < origin + BLOCK:
            for field in range(START_FIELDS):
                ring[field * BLOCK + spare + lane] = ring[field * BLOCK + at]
            put_starts_at(lanes, lane, _STRIDE, spare + lane)


@njit(**INLINED)
def _take_pixels(lanes, lane, points, priors, n):
    """Scene n of `points` and its gravity prior (`refinement.prior_of`) onto the lane, for its
    refinements."""
    for i in range(4):
        lanes[(_PIXELS + 2 * i) * _STRIDE + lane] = points[n, i, 0]
        lanes[(_PIXELS + 2 * i + 1) * _STRIDE + lane] = points[n, i, 1]
    prior = prior_of(priors, n)
    _put3(lanes, _PRIOR, lane, prior[0:3])
    lanes[(_PRIOR + 3) * _STRIDE + lane] = prior[3]


# Without Numba's reference counting (`_nrt=False`), as its helpers (`flags.INLINED`): they
# take `lanes` and `ring`, and where such a helper has a loop or several exits, each call kept an
# atomic increment and decrement of the arrays' counts (docs/performance.md, "Behind the comments"
# 5). The arrays come from `solve_batch`, which holds them
# for the whole call. The kernels it calls state their own (`block_starts`, `put_scene` and
# `assessed` do not count either; `flags.borrowing_array_returns` checks them all).
@njit(cache=True, error_model="numpy", _nrt=False)
def _solve_lanes(
    points,
    camera,
    luminaire,
    heights,
    priors,
    sigma,
    limit,
    max_reprojection,
    box,
    rotation,
    position,
    alternative_rotation,
    alternative_position,
    covariance,
    codes,
    rms,
    lanes,
    scene,
    ring,
    tuning,
):
    # Neither returns an array, whose reference this kernel would keep (`flags.INLINED`).
    fx, fy, cx, cy, coefficients, distorted = camera_model(camera)
    geometry = luminaire_geometry(luminaire)
    w = world12(geometry[0])
    centre = geometry[1]
    implausible = tuning[AT_IMPLAUSIBLE] * limit
    screen = tuning[AT_SCREEN]
    with_prior = priors.shape[0] > 0
    # The scenes first.. of the batch, whose starts are computed a block at a time, into the
    # ring's block r, at `origin` in it.
    first, r, origin = 0, -1, 0
    waiting = 0
    busy = True
    while busy:
        busy = False
        for lane in range(LANES):
            state = lanes[_STATE * _STRIDE + lane]
            if state == _STARTING or state == _RUNNING:
                busy = True
                continue
            if state == _FINISHED:
                # `ml.refine_scene`'s loop body, after `refinement.refine`.
                record(
                    lanes,
                    lane,
                    _STRIDE,
                    lanes[_COST * _STRIDE + lane],
                    _get9(lanes, _ROTATION, lane),
                    _get3(lanes, _POSITION, lane),
                    _get21(lanes, _UPPER, lane),
                    centre,
                )
            lanes[_STATE * _STRIDE + lane] = _IDLE
            while True:
                n = scene[lane]
                if n >= 0:
                    s = next_start(lanes, lane, _STRIDE, ring, centre)
                    if s >= 0:
                        _load(lanes, lane, ring, s, limit, screen)
                        busy = True
                        break
                    result = settle(lanes, lane, _STRIDE, limit, box, sigma * sigma, ring, centre, not with_prior)
                    put_scene(
                        rotation,
                        position,
                        alternative_rotation,
                        alternative_position,
                        covariance,
                        n,
                        result,
                        sigma * sigma,
                    )
                    codes[n], rms[n] = assessed(
                        result[0],
                        result[1],
                        points,
                        rotation,
                        position,
                        covariance,
                        n,
                        centre,
                        max_reprojection,
                        prior_of(priors, n),
                    )
                    scene[lane] = -1
                if waiting == points.shape[0]:
                    break
                n = waiting
                waiting += 1
                if n == first + BLOCK or n == 0:
                    first, r = n, (r + 1) % _RING
                    origin = r * _BLOCK_SIZE
                    _free_block(ring, origin, lanes, scene)
                    block = ring[origin : origin + _BLOCK_SIZE]
                    fill_block(block, points, heights, priors, first)
                    block_starts(block, BLOCK, geometry, w, fx, fy, cx, cy, coefficients, distorted)
                if not take_starts(ring, origin + n - first, lanes, lane, _STRIDE):
                    put_scene(
                        rotation, position, alternative_rotation, alternative_position, covariance, n, NO_SCENE, 1.0
                    )
                    codes[n], rms[n] = status.DEGENERATE, np.nan
                    continue
                _take_pixels(lanes, lane, points, priors, n)
                scene[lane] = n
        if busy:
            _step(lanes, w, centre, fx, fy, cx, cy, coefficients, distorted, implausible, with_prior, tuning)


# `_step`'s arguments as `_solve_lanes` passes them.
_STEP_SIGNATURE = (
    types.float64[::1],
    types.UniTuple(types.float64, 12),
    types.UniTuple(types.float64, 3),
    types.float64,
    types.float64,
    types.float64,
    types.float64,
    types.UniTuple(types.float64, 12),
    types.boolean,
    types.float64,
    types.boolean,
    types.UniTuple(types.float64, len(DEFAULT_TUNING)),
)


@functools.cache
def _load_step():
    """`_step`'s own machine code, compiled or loaded from the cache, before `_solve_lanes`'s.
    Numba links a copy of each compiled function that a compiled caller calls into the caller's
    code and optimises it again there, and a process runs the first copy it loaded. The process
    that compiles `_solve_lanes` compiles `_step` on its own first; a process that loads
    `_solve_lanes` from the cache would otherwise run the caller's copy, which spills more
    registers (docs/performance.md, "Behind the comments" 14) and rounds differently, so a
    batch's results would depend on whether the process compiled the solver."""
    _step.compile(_STEP_SIGNATURE)


def solve_batch(
    points,
    camera,
    luminaire,
    heights,
    sigma_px: float,
    probability: float,
    max_reprojection: float,
    priors=None,
    box=UNBOUNDED,
    options=None,
):
    """The whole maximum-likelihood solver on a batch, `ml.solve_one`'s steps for every scene:
    Section III's reconstruction, the four starts (both branches of the planar ambiguity from
    the homography, `planar.planar_branches`; absolute orientation; V-P4L: the basic algorithm
    for a level luminaire, else V-P4L-DH 2D at `heights` or at the absolute pose's height where
    `heights` is NaN), and the refinements from them, `LANES` scenes at a time.

    points: (N, 4, 2) pixels; heights: (N,) metres or NaN, or (0,) for none; priors: (N, 4), each
    scene's gravity prior (`refinement.prior_of`), or None for none: the poses are then the
    maximum a posteriori ones and the chi-square tests count the prior's two degrees of freedom;
    box: the position's bounds (`minima.inside`), which a minimum must be inside to win. Returns rotation
    (N, 3, 3), position (N, 3), alternative rotation and position (NaN unless "ambiguous"),
    covariance (N, 6, 6), status codes (N,) and the reprojection RMS (N,) pixels, with
    `assessment.assess`'s rules applied (max_reprojection: a fraction of the longer image
    diagonal). options: the refinement's tunables (`options.RefineOptions`, None for the defaults; `probability` is the
    chi-square tests' own).
    """
    outputs = empty_outputs(points.shape[0]) + (np.empty(points.shape[0]),)
    sigma = float(sigma_px)
    _load_step()
    # The lanes' records (zeros: every lane _IDLE), each lane's scene (-1 for none) and the ring
    # of blocks of starts.
    lanes, scene, ring = np.zeros(_FIELDS * _STRIDE), np.full(LANES, -1), np.empty((_RING + 1) * _BLOCK_SIZE)
    priors = NO_PRIORS if priors is None else priors
    _solve_lanes(
        np.ascontiguousarray(points),
        camera.parameters,
        luminaire.parameters,
        heights,
        priors,
        sigma,
        chi_square_quantile(probability, 2 + prior_dof(priors)) * sigma * sigma,
        float(max_reprojection),
        box,
        *outputs,
        lanes,
        scene,
        ring,
        DEFAULT_TUNING if options is None else options.kernel(),
    )
    return outputs
