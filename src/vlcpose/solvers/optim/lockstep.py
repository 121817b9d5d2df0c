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

The lanes earn their place: on bench_solvers' scenes a pose takes 1.3 us of CPU here against
4.1-4.3 us in the plain loop over the scenes calling `ml._solve_one`, which in parallel over
this machine's 2 cores could reach at most 0.6 of the lanes' throughput on one
(`benchmarks/bench_scheduler.py`, docs/performance.md).

The lanes' state is one flat array of `soa` records, field f of lane l at f * _STRIDE + l: with
_STRIDE a constant, the compiler sees that no lane's fields overlap another's. A lane's record
begins with its scene's record (`minima.SCENE_FIELDS`: its starts taken and the minima found),
which `_step` reads its known minima from, and goes on with the refinement's own fields.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit, types

from ... import status
from ...jit.flags import FAST, INLINED, INLINED_FAST
from .. import soa
from .luminaire_starts import BLOCK_FIELDS, block_starts, fill_block, luminaire_geometry, take_starts, world12
from .minima import (
    NO_SCENE,
    SCENE_FIELDS,
    UNBOUNDED,
    found_count,
    known_basin,
    next_start,
    put_starts_at,
    record,
    screen_cost,
    settle,
    starts_at,
)
from .ml import IMPLAUSIBLE, NO_PRIORS, assessed, camera_model, chi_square_quantile, empty_outputs, prior_dof, put_scene
from .normal_equations import NO_NORMAL, accumulate, accumulate_rotation
from .refinement import (
    ATTEMPTS,
    DAMPING_START,
    EXACT_COST,
    MAX_ITERATIONS,
    attempt,
    damping_kept,
    damping_raised,
    gravity_residual,
    left_rotation,
    multiply9,
    prior_of,
    project_vertex,
    screened_out,
    screened_start,
    vertex_rows,
)
from .starts import BLOCK, START_FIELDS, start_pose

LANES = 32
# The blocks of starts the ring holds, before its last: 128 scenes, which about 1.5 % of the
# scenes outlast on their lane at the Table II noise (298 of bench_solvers' 20,000 at tilt 0).
_RING = 4
# The values a block of starts takes in the ring.
_BLOCK_SIZE = BLOCK_FIELDS * BLOCK
# Each lane has a place in the ring's last block for its scene's moved starts (`_free_block`).
assert LANES <= BLOCK
# Field f of lane l sits at f * _STRIDE + l: a stride of 40 doubles (5 cache lines) spreads a
# lane's fields over every cache set, where 32 (4 lines) would crowd them into a quarter of them.
_STRIDE = LANES + 8
# Lane states. A refinement enters as _STARTING; its first step evaluates the start.
_IDLE, _STARTING, _RUNNING, _FINISHED, _INVALID, _SCREENED, _JOINED = 0, 1, 2, 3, 4, 5, 6
# Fields of a lane, after its scene's record: its refinement's pose (rotation rows, position),
# sum of squares, J^T J as `normal_equations` gives it, J^T r, damping, growth factor, attempts
# and iterations so far, its scene's pixels (u, v of each vertex) and its state; the next
# attempt's damped step, solved at the end of the step before (see `_step`): whether solved, the
# step and its decrease terms; whether the lane's last step was accepted, for `_joined`; the
# refinement's `screen_cost`; and its scene's gravity prior (`refinement.prior_of`).
(
    _ROTATION,
    _POSITION,
    _COST,
    _UPPER,
    _GRADIENT,
    _DAMPING,
    _GROWTH,
    _ATTEMPTS,
    _ITERATIONS,
    _PIXELS,
    _STATE,
    _SOLVED,
    _STEP,
    _PREDICTED,
    _DAMPING_TERM,
    _ACCEPTED,
    _SCREEN,
    _PRIOR,
    _FIELDS,
) = soa.layout(9, 3, 1, 21, 6, 1, 1, 1, 1, 8, 1, 1, 6, 1, 1, 1, 1, 4, first=SCENE_FIELDS)


@njit(**INLINED)
def _get(lanes, field, lane):
    return soa.get(lanes, field, lane, _STRIDE)


@njit(**INLINED)
def _get3(lanes, field, lane):
    return soa.get3(lanes, field, lane, _STRIDE)


@njit(**INLINED)
def _get6(lanes, field, lane):
    return soa.get6(lanes, field, lane, _STRIDE)


@njit(**INLINED)
def _get9(lanes, field, lane):
    return soa.get9(lanes, field, lane, _STRIDE)


@njit(**INLINED)
def _get21(lanes, field, lane):
    return soa.get21(lanes, field, lane, _STRIDE)


@njit(**INLINED)
def _put3(lanes, field, lane, values):
    soa.put3(lanes, field, lane, _STRIDE, values)


@njit(**INLINED)
def _put6(lanes, field, lane, values):
    soa.put6(lanes, field, lane, _STRIDE, values)


@njit(**INLINED)
def _put9(lanes, field, lane, values):
    soa.put9(lanes, field, lane, _STRIDE, values)


@njit(**INLINED)
def _put21(lanes, field, lane, values):
    soa.put21(lanes, field, lane, _STRIDE, values)


@njit(**INLINED_FAST)
def _with_vertex(sums, i, q, t, w, pixels, fx, fy, cx, cy, d, distorted):
    """`_at_trial`'s sums with vertex i added."""
    cost, front, upper, gradient = sums
    ahead, ru, rv, x, y, iz, o0, o1, o2 = project_vertex(
        q, t, w[3 * i], w[3 * i + 1], w[3 * i + 2], pixels[2 * i], pixels[2 * i + 1], fx, fy, cx, cy, d, distorted
    )
    row_u, row_v = vertex_rows(q, x, y, iz, o0, o1, o2, fx, fy, d, distorted)
    upper, gradient = accumulate(upper, gradient, row_u, ru)
    upper, gradient = accumulate(upper, gradient, row_v, rv)
    return cost + (ru * ru + rv * rv), front & ahead, upper, gradient


@njit(**INLINED_FAST)
def _at_trial(q, t, w, pixels, fx, fy, cx, cy, d, distorted, prior, with_prior):
    """`refinement.evaluate` and `normal_equations.normal_equations` on tuples, for the four
    vertices of a luminaire (pose q, t; the world vertices `w` and their pixels as 12- and
    8-tuples) and the gravity prior's two rows (`refinement.gravity_residual`, exact zeros for
    none): (sum of squares, all vertices in front, J^T J as a 21-tuple, J^T r, then the same
    three of the vertices alone, for `refinement.screened_start`). Unrolled by
    hand: a loop left inside the loop over lanes would stop its vectorisation. The fixed-size
    path of the refinement, for `solve`'s batch of four-point scenes, bench_solvers' "ml" rows."""
    sums = (0.0, True, NO_NORMAL, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    sums = _with_vertex(sums, 0, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    sums = _with_vertex(sums, 1, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    sums = _with_vertex(sums, 2, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    cost, front, upper, gradient = _with_vertex(sums, 3, q, t, w, pixels, fx, fy, cx, cy, d, distorted)
    if not with_prior:
        return cost, front, upper, gradient, cost, upper, gradient
    r0, r1, row0, row1 = gravity_residual(q, prior)
    joint_upper, joint_gradient = accumulate_rotation(upper, gradient, row0, r0)
    joint_upper, joint_gradient = accumulate_rotation(joint_upper, joint_gradient, row1, r1)
    return cost + (r0 * r0 + r1 * r1), front, joint_upper, joint_gradient, cost, upper, gradient


@njit(**INLINED_FAST)
def _joined(lanes, centre):
    """_JOINED on every lane whose accepted step entered the basin of its scene's first minimum
    (`refinement.in_basin`), as `refinement.refine` tests: a refinement can meet the minimum of the start refined
    first. A loop of its own over the lanes; a lane whose scene has no minimum yet is left as it
    is."""
    for lane in range(LANES):
        count = found_count(lanes, lane, _STRIDE)
        q, t, cost = _get9(lanes, _ROTATION, lane), _get3(lanes, _POSITION, lane), _get(lanes, _COST, lane)
        inside = known_basin(lanes, lane, _STRIDE, 0, cost, q, t, centre) & (count > 0)
        entered = (_get(lanes, _ACCEPTED, lane) != 0.0) & inside
        lanes[_STATE * _STRIDE + lane] = _JOINED if entered else _get(lanes, _STATE, lane)


@njit(**INLINED_FAST)
def _attempts(lanes, w, fx, fy, cx, cy, d, distorted, implausible, with_prior):
    """`_step`'s loop over the lanes; `with_prior` (a constant) whether the lanes' scenes have a
    gravity prior."""
    for lane in range(LANES):
        state = _get(lanes, _STATE, lane)
        starting, running = state == _STARTING, state == _RUNNING
        q, t, cost = _get9(lanes, _ROTATION, lane), _get3(lanes, _POSITION, lane), _get(lanes, _COST, lane)
        upper, gradient = _get21(lanes, _UPPER, lane), _get6(lanes, _GRADIENT, lane)
        damping, growth = _get(lanes, _DAMPING, lane), _get(lanes, _GROWTH, lane)
        attempts, iterations = _get(lanes, _ATTEMPTS, lane), _get(lanes, _ITERATIONS, lane)
        solved, step = _get(lanes, _SOLVED, lane) != 0.0, _get6(lanes, _STEP, lane)
        predicted, damping_term = _get(lanes, _PREDICTED, lane), _get(lanes, _DAMPING_TERM, lane)
        moved = multiply9(left_rotation(-step[0], -step[1], -step[2]), q)
        trial_q = q if starting else moved
        trial_t = t if starting else (t[0] - step[3], t[1] - step[4], t[2] - step[5])
        pixels = _get6(lanes, _PIXELS, lane) + (_get(lanes, _PIXELS + 6, lane), _get(lanes, _PIXELS + 7, lane))
        prior = _get3(lanes, _PRIOR, lane) + (_get(lanes, _PRIOR + 3, lane),)
        (trial_cost, front, trial_upper, trial_gradient, pixel_cost, pixel_upper, pixel_gradient) = _at_trial(
            trial_q, trial_t, w, pixels, fx, fy, cx, cy, d, distorted, prior, with_prior
        )
        accepted = running & solved & front & (trial_cost < cost)
        kept_damping = damping_kept(damping, cost, trial_cost, predicted, damping_term)
        raised_damping, raised_growth = damping_raised(damping, growth)
        valid = front & math.isfinite(trial_cost)
        exact = trial_cost < EXACT_COST
        last = (iterations + 1.0 == MAX_ITERATIONS) | exact
        out_of_attempts = attempts + 1.0 == ATTEMPTS
        rejected = running & (not accepted)
        take = starting | accepted
        if starting:
            state = (_FINISHED if exact else _RUNNING) if valid else _INVALID
        elif accepted:
            state = _FINISHED if last else _RUNNING
        elif rejected:
            state = _FINISHED if out_of_attempts else _RUNNING
        damping = (
            DAMPING_START if starting else (kept_damping if accepted else (raised_damping if rejected else damping))
        )
        growth = 2.0 if take else (raised_growth if rejected else growth)
        attempts = 0.0 if take else (attempts + 1.0 if rejected else attempts)
        iterations = 0.0 if starting else (iterations + 1.0 if accepted else iterations)
        q, t, cost = (trial_q, trial_t, trial_cost) if take else (q, t, cost)
        upper, gradient = (trial_upper, trial_gradient) if take else (upper, gradient)
        solved, step, predicted, damping_term, converged = attempt(upper, gradient, damping, cost, implausible)
        # A lane _STARTING evaluated its start: the trial's points' model is the start's. Without
        # a prior it is the whole model, whose step `attempt` has just solved.
        screen = _get(lanes, _SCREEN, lane)
        if with_prior:
            screened = solved & screened_start(pixel_upper, pixel_gradient, pixel_cost, damping, screen)
        else:
            screened = solved & screened_out(cost, predicted, damping, damping_term, screen)
        state = _FINISHED if (state == _RUNNING) & converged else state
        state = _SCREENED if (state == _RUNNING) & starting & screened else state
        _put9(lanes, _ROTATION, lane, q)
        _put3(lanes, _POSITION, lane, t)
        lanes[_COST * _STRIDE + lane] = cost
        _put21(lanes, _UPPER, lane, upper)
        _put6(lanes, _GRADIENT, lane, gradient)
        lanes[_DAMPING * _STRIDE + lane] = damping
        lanes[_GROWTH * _STRIDE + lane] = growth
        lanes[_ATTEMPTS * _STRIDE + lane] = attempts
        lanes[_ITERATIONS * _STRIDE + lane] = iterations
        lanes[_STATE * _STRIDE + lane] = state
        lanes[_SOLVED * _STRIDE + lane] = 1.0 if solved else 0.0
        _put6(lanes, _STEP, lane, step)
        lanes[_PREDICTED * _STRIDE + lane] = predicted
        lanes[_DAMPING_TERM * _STRIDE + lane] = damping_term
        lanes[_ACCEPTED * _STRIDE + lane] = 1.0 if accepted else 0.0


@njit(cache=True, fastmath=FAST, error_model="numpy")
def _step(lanes, w, centre, fx, fy, cx, cy, d, distorted, implausible, with_prior):
    """One attempt of `refinement.refine`'s loop on every lane: the damped step solved at the end
    of the step before, its trial pose evaluated, and the step kept or the damping raised, by
    its rules. A lane _STARTING evaluates its start instead. Each lane then solves
    its next attempt's step, so that a lane at a minimum finishes now rather than spend a step
    finding out. A lane that stops says how in its state: _FINISHED (its pose, sum of squares
    and normal matrix are the refinement's result), _INVALID (the start has a vertex behind
    the camera or is not finite), _SCREENED (`refinement.screened_start`: the start is not refined) or
    _JOINED (it entered the basin of its scene's first minimum).
    Every lane computes everything and keeps what its state asks for: no branch, so that the
    loop over lanes runs in SIMD instructions."""
    # The loop twice, for a lens without distortion and with: a loop with the test inside would
    # compute the lens model at every vertex either way (measured at tilt 20, 20,000 scenes:
    # 4,506 cycles a step so, 4,250 with the lens model left out of the code). And for a batch
    # without a gravity prior and with one: the prior's rows and the screening on the points'
    # own model (`refinement.screened_start`, a second damped solve) cost a batch without a prior
    # 15-18 % (measured against main on bench_priors' two conditions) when left in.
    if with_prior:
        if distorted:
            _attempts(lanes, w, fx, fy, cx, cy, d, True, implausible, True)
        else:
            _attempts(lanes, w, fx, fy, cx, cy, d, False, implausible, True)
    elif distorted:
        _attempts(lanes, w, fx, fy, cx, cy, d, True, implausible, False)
    else:
        _attempts(lanes, w, fx, fy, cx, cy, d, False, implausible, False)
    _joined(lanes, centre)


@njit(**INLINED)
def _load(lanes, lane, ring, s, limit):
    """Put start s of the lane's scene (its starts in `ring`) on the lane, _STARTING, with its
    `minima.screen_cost`."""
    q, t = start_pose(ring, starts_at(lanes, lane, _STRIDE), s)
    _put9(lanes, _ROTATION, lane, q)
    _put3(lanes, _POSITION, lane, t)
    lanes[_SCREEN * _STRIDE + lane] = screen_cost(lanes, lane, _STRIDE, limit)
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


# Without Numba's reference counting (`_nrt=False`), as its helpers (`compiled.INLINED`): they
# take `lanes` and `ring`, and where such a helper has a loop or several exits, each call kept an
# atomic increment and decrement of the arrays' counts (about 20 a scene, 15 % of the compiled
# code's time at tilt 20, sampled with perf). The arrays come from `solve_batch`, which holds them
# for the whole call. The kernels it calls state their own (`block_starts`, `put_scene` and
# `assessed` do not count either; `compiled.borrowing_array_returns` checks them all).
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
):
    # Neither returns an array, whose reference this kernel would keep (`compiled.INLINED`).
    fx, fy, cx, cy, coefficients, distorted = camera_model(camera)
    geometry = luminaire_geometry(luminaire)
    w = world12(geometry[0])
    centre = geometry[1]
    implausible = IMPLAUSIBLE * limit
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
                        _load(lanes, lane, ring, s, limit)
                        busy = True
                        break
                    result = settle(lanes, lane, _STRIDE, limit, box, sigma * sigma)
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
            _step(lanes, w, centre, fx, fy, cx, cy, coefficients, distorted, implausible, with_prior)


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
)


@functools.cache
def _load_step():
    """`_step`'s own machine code, compiled or loaded from the cache, before `_solve_lanes`'s.
    Numba links a copy of each compiled function that a compiled caller calls into the caller's
    code and optimises it again there, and a process runs the first copy it loaded. The process
    that compiles `_solve_lanes` compiles `_step` on its own first; a process that loads
    `_solve_lanes` from the cache would otherwise run the caller's copy, which spills more
    registers (measured: 18 % more cycles in `_step`, 7 % in all) and rounds differently, so a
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
    diagonal).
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
    )
    return outputs
