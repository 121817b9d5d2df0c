"""The batch solver's lanes (`lockstep`): 32 scenes' refinements side by side, each lane's fields
at a stride in one array, and one step of all of them at once, the same arithmetic as
`refinement`'s loop, written so that the compiler runs it in SIMD lanes."""

from __future__ import annotations

import math

from numba import njit

from ...jit.flags import FAST, INLINED, INLINED_FAST
from .. import soa
from .luminaire_starts import BLOCK_FIELDS
from .minima import (
    SCENE_FIELDS,
    found_count,
    known_basin,
)
from .normal_equations import NO_NORMAL, accumulate, accumulate_rotation
from .refinement import (
    AT_ATTEMPTS,
    AT_CONVERGED,
    AT_CONVERGED_IMPLAUSIBLE,
    AT_DAMPING_FLOOR,
    AT_DAMPING_REJECTED,
    AT_DAMPING_START,
    AT_EXACT_COST,
    AT_ITERATIONS,
    AT_SCREEN_DECREASE,
    attempt,
    damping_kept,
    damping_raised,
    screened_out,
    screened_start,
)
from .residuals import gravity_residual, left_rotation, multiply9, project_vertex, vertex_rows
from .starts import BLOCK

LANES = 32


# The blocks of starts the ring holds, before its last: 128 scenes, which few scenes outlast on
# their lane at the Table II noise (docs/performance.md, "Behind the comments" 2).
_RING = 4


# The values a block of starts takes in the ring.
_BLOCK_SIZE = BLOCK_FIELDS * BLOCK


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
    (`basins.in_basin`), as `refinement.refine` tests: a refinement can meet the minimum of the start refined
    first. A loop of its own over the lanes; a lane whose scene has no minimum yet is left as it
    is."""
    for lane in range(LANES):
        count = found_count(lanes, lane, _STRIDE)
        q, t, cost = _get9(lanes, _ROTATION, lane), _get3(lanes, _POSITION, lane), _get(lanes, _COST, lane)
        inside = known_basin(lanes, lane, _STRIDE, 0, cost, q, t, centre) & (count > 0)
        entered = (_get(lanes, _ACCEPTED, lane) != 0.0) & inside
        lanes[_STATE * _STRIDE + lane] = _JOINED if entered else _get(lanes, _STATE, lane)


@njit(**INLINED_FAST)
def _attempts(lanes, w, fx, fy, cx, cy, d, distorted, implausible, with_prior, tuning):
    """`_step`'s loop over the lanes; `with_prior` (a constant) whether the lanes' scenes have a
    gravity prior; `tuning` the refinement's tunables (`options.RefineOptions.kernel`)."""
    least, floor = tuning[AT_DAMPING_REJECTED], tuning[AT_DAMPING_FLOOR]
    converged_at, loosely = tuning[AT_CONVERGED], tuning[AT_CONVERGED_IMPLAUSIBLE]
    iteration_cap, attempt_cap, fraction = tuning[AT_ITERATIONS], tuning[AT_ATTEMPTS], tuning[AT_SCREEN_DECREASE]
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
        kept_damping = damping_kept(damping, cost, trial_cost, predicted, damping_term, floor)
        raised_damping, raised_growth = damping_raised(damping, growth, least)
        valid = front & math.isfinite(trial_cost)
        exact = trial_cost < tuning[AT_EXACT_COST]
        last = (iterations + 1.0 == iteration_cap) | exact
        out_of_attempts = attempts + 1.0 == attempt_cap
        rejected = running & (not accepted)
        take = starting | accepted
        if starting:
            state = (_FINISHED if exact else _RUNNING) if valid else _INVALID
        elif accepted:
            state = _FINISHED if last else _RUNNING
        elif rejected:
            state = _FINISHED if out_of_attempts else _RUNNING
        damping = (
            tuning[AT_DAMPING_START]
            if starting
            else (kept_damping if accepted else (raised_damping if rejected else damping))
        )
        growth = 2.0 if take else (raised_growth if rejected else growth)
        attempts = 0.0 if take else (attempts + 1.0 if rejected else attempts)
        iterations = 0.0 if starting else (iterations + 1.0 if accepted else iterations)
        q, t, cost = (trial_q, trial_t, trial_cost) if take else (q, t, cost)
        upper, gradient = (trial_upper, trial_gradient) if take else (upper, gradient)
        solved, step, predicted, damping_term, converged = attempt(
            upper, gradient, damping, cost, implausible, converged_at, loosely
        )
        # A lane _STARTING evaluated its start: the trial's points' model is the start's. Without
        # a prior it is the whole model, whose step `attempt` has just solved.
        screen = _get(lanes, _SCREEN, lane)
        if with_prior:
            screened = solved & screened_start(pixel_upper, pixel_gradient, pixel_cost, damping, screen, fraction)
        else:
            screened = solved & screened_out(cost, predicted, damping, damping_term, screen, fraction)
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
def _step(lanes, w, centre, fx, fy, cx, cy, d, distorted, implausible, with_prior, tuning):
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
    # compute the lens model at every vertex either way. And for a batch without a gravity prior
    # and with one: the prior's rows and the screening on the points' own model
    # (`refinement.screened_start`, a second damped solve) would cost a batch without a prior
    # when left in (docs/performance.md, "Behind the comments" 3).
    if with_prior:
        if distorted:
            _attempts(lanes, w, fx, fy, cx, cy, d, True, implausible, True, tuning)
        else:
            _attempts(lanes, w, fx, fy, cx, cy, d, False, implausible, True, tuning)
    elif distorted:
        _attempts(lanes, w, fx, fy, cx, cy, d, True, implausible, False, tuning)
    else:
        _attempts(lanes, w, fx, fy, cx, cy, d, False, implausible, False, tuning)
    _joined(lanes, centre)
