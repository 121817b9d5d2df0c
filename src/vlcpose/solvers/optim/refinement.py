"""The maximum-likelihood refinement of a camera pose to K known points: Levenberg-Marquardt.

Every pose solver of vlcpose that refines (`ml`, for a luminaire's four vertices; a point set
of any K >= 3 later) calls `refine` here; this module is the whole of the cost and its loop,
in the order below.

The cost. Point i (of K) is at P_i in the world, metres, and seen at pixel p_i. For the pose
with world_from_camera R and camera centre t (eq. (2): P^w = R P^c + t), it lies at
P^c_i = R^T (P_i - t) in the camera and projects to pi(P^c_i) = (fx xd + cx, fy yd + cy), where
(xd, yd) is OpenCV's lens model (`camera.distort`) at (x / z, y / z) of P^c_i (the pixels of
eq. (1)). With independent Gaussian noise of one standard deviation on every pixel coordinate,
the maximum-likelihood pose minimises the sum of squares

    C(R, t) = sum over the points seen of |pi(R^T (P_i - t)) - p_i|^2,

subject to cheirality: every point seen in front of the camera (z > 0). A point not seen is a
NaN row of `points` and is left out. For a planar target the mirror pose behind the camera
reprojects the same pixels; a step that would put a point behind the camera is rejected like a
step that raises the cost, so no refinement reaches it. `evaluate` gives the residuals, rows
2i and 2i + 1 for point i, and their Jacobian.

The prior. An IMU at rest measures the direction of gravity (down) in the camera, g, to about a
degree. The pose's own down direction in the camera is R^T (0, 0, -1); equivalently R g is
(0, 0, -1) in the world. Two more residuals (`gravity_residual`, rows 2K and 2K + 1) make the
cost the negative log posterior, the maximum a posteriori pose its minimum:

    C(R, t) + k^2 |s(R g)|^2,   s(a, b, c) = 2 (a, b) / (1 - c),

s the stereographic projection from the world's up, whose norm is 2 tan(theta / 2) for the
angle theta between R g and down (theta to first order: the residual is the angle, per axis
across the direction), and k = sigma_px / sigma_g, which puts the prior's angle in the pixels'
units. k = 0 and g = 0 is no prior: its rows are exact zeros. The normal equations and all that
follows take whatever rows there are (`workspace` is sized by rows), so the covariance
sigma_px^2 (J^T J)^-1 includes the prior.

The parametrisation (docs/conventions.md, "Uncertainty"): six parameters (omega, t), omega a
small rotation in the world frame, R = exp([omega]x) R0, and t the camera position. So
dP^c/domega = R^T [P - t]x and dP^c/dt = -R^T (`vertex_rows`). A step is applied by a
retraction that agrees with the exponential to second order (`left_rotation`). At the minimum,
sigma^2 (J^T J)^-1 is the pose's covariance, and at the truth the Cramer-Rao bound
(`uncertainty.crlb`), in the same parameters.

The damping: Marquardt's relative damping with Nielsen's rule. Each attempt solves
(H + lambda diag(H)) x = g for H = J^T J and g = J^T r (`normal_equations`) and tries the pose
moved by -x. lambda starts at DAMPING_START; after an accepted step it shrinks by up to 3 as the
gain ratio (actual over predicted decrease) nears 1, down to DAMPING_FLOOR (`damping_kept`);
after a rejected attempt (the cost not lower, a point behind the camera, or the damped matrix
not positive definite) it grows by a factor that doubles each time, to at least
DAMPING_REJECTED (`damping_raised`).

Every constant named here is a default of `options.RefineOptions` (`vlcpose.RefineOptions`),
which a caller may set; the kernels take them as one tuple (`DEFAULT_TUNING`).

The stopping tests, as `refine` makes them:
1. exact: the cost is below EXACT_COST (noise-free points);
2. converged: the model's predicted decrease g^T x is at most CONVERGED of the cost (more
   loosely, CONVERGED_IMPLAUSIBLE, for a cost above `implausible`, a minimum no caller trusts);
3. stuck or long: ATTEMPTS attempts in a row rejected, or MAX_ITERATIONS iterations;
4. screened out, at the start's first attempt only (`screened_start`): the points' own model
   promises too little for the minimum it leads to to matter beside one already found;
5. joined: an accepted step entered the quadratic basin of a minimum already found (`in_basin`),
   from which the refinement could only reach that minimum again.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import FAST, INLINED, INLINED_FAST
from .basins import in_basin
from .normal_equations import NO_NORMAL, damped_step, normal_equations
from .residuals import (
    evaluate,
    evaluate_prior,
    rotate_left,
    rows9,
)
from .verdict import IMPLAUSIBLE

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
# Stop when the step's predicted decrease is below this fraction of the cost (far below the
# noise: the pose moves by about 1e-5 of its standard deviation), or the cost is exact.
CONVERGED = 1e-10
EXACT_COST = 1e-24
# A minimum whose sum of squares exceeds `implausible` (4 times the chi-square limit) is never
# returned as ok nor makes a scene ambiguous: it is located to this looser fraction of its cost,
# which Gauss-Newton, converging only linearly on large residuals, reaches in far fewer steps.
CONVERGED_IMPLAUSIBLE = 1e-4
# A start is screened out (`screened_out`) when, at the start, the Gauss-Newton model promises a
# decrease of at most SCREEN_DECREASE of the sum of squares and its own minimum (the sum of squares
# less that decrease) exceeds the caller's `screen` (`minima.screen_cost`: SCREEN times the
# larger of the chi-square limit and the best minimum found). Measured on the bench_accuracy
# conditions (20,000 scenes each), no start so screened would have reached a new minimum below
# 5.6 times that larger sum of squares (some crawl into the best minimum's own basin, which is
# known). The same test after later steps, or at 4 or 8 times, stopped refinements that went on
# past a saddle between the two planar branches, where the model promises little, to a sum of
# squares tens of times lower, some of them within the chi-square limit.
# With a gravity prior the test is made on the points' rows alone (`screened_start`): the prior
# is no more than nearly linear in the rotation, so at a start on the wrong planar branch the
# joint model promises a large decrease (turning the rotation to gravity) and no start would be
# screened, each crawling to the known minimum instead (it doubled the cost of a batch on the
# level Table II scene). The points' model minimum is a lower bound of the joint one, since the
# prior adds a sum of squares: above the screen, no minimum near the start can matter either.
SCREEN = 16.0
SCREEN_DECREASE = 0.25

# Where each tunable sits in the tuple the kernels take (`options.RefineOptions.kernel`), the
# numbers above by default.
AT_ITERATIONS, AT_ATTEMPTS, AT_DAMPING_START, AT_DAMPING_REJECTED, AT_DAMPING_FLOOR = 0, 1, 2, 3, 4
AT_CONVERGED, AT_CONVERGED_IMPLAUSIBLE, AT_EXACT_COST, AT_IMPLAUSIBLE, AT_SCREEN, AT_SCREEN_DECREASE = range(5, 11)
# The defaults as that tuple (`IMPLAUSIBLE` is the verdict's, in chi-square limits).
DEFAULT_TUNING = (
    float(MAX_ITERATIONS),
    float(ATTEMPTS),
    DAMPING_START,
    DAMPING_REJECTED,
    DAMPING_FLOOR,
    CONVERGED,
    CONVERGED_IMPLAUSIBLE,
    EXACT_COST,
    IMPLAUSIBLE,
    SCREEN,
    SCREEN_DECREASE,
)


# 1. The cost.


@njit(cache=True, error_model="numpy")
def workspace(rows):
    """The scratch arrays of `refine` for `rows` residuals (2 per point, then PRIOR_ROWS),
    made once per batch (a refinement allocates nothing): jacobian, residual, their trial
    copies, the trial pose and the current pose. Views of a few arrays: an index gives a view
    for free, where a reshape in compiled code costs about 45 ns."""
    jacobians, residuals = np.empty((2, rows, 6)), np.empty((2, rows))
    rotations, vectors3 = np.empty((2, 3, 3)), np.empty((2, 3))
    return (
        jacobians[0],
        residuals[0],
        jacobians[1],
        residuals[1],
        rotations[0],
        vectors3[0],
        rotations[1],
        vectors3[1],
    )


# 2. The parametrisation: a step's retraction.


@njit(**INLINED)
def _copy_pose(rotation, position, rotation_out, position_out):
    for i in range(3):
        position_out[i] = position[i]
        for j in range(3):
            rotation_out[i, j] = rotation[i, j]


# 3. The damping.


@njit(**INLINED_FAST)
def model_decrease(upper, gradient, step):
    """The two terms of the damped model's decrease g^T (H + D)^-1 g + step^T D step, for
    H = `upper` (21-tuple) and D its damped diagonal: (g^T step, step^T diag(H) step)."""
    # Unrolled: indexing a tuple by a loop variable would stop `lockstep`'s vectorisation.
    predicted = (
        gradient[0] * step[0]
        + gradient[1] * step[1]
        + gradient[2] * step[2]
        + gradient[3] * step[3]
        + gradient[4] * step[4]
        + gradient[5] * step[5]
    )
    damping_term = (
        upper[0] * step[0] * step[0]
        + upper[6] * step[1] * step[1]
        + upper[11] * step[2] * step[2]
        + upper[15] * step[3] * step[3]
        + upper[18] * step[4] * step[4]
        + upper[20] * step[5] * step[5]
    )
    return predicted, damping_term


@njit(**INLINED_FAST)
def damping_kept(damping, cost, trial_cost, predicted, damping_term, floor):
    """Nielsen's rule after an accepted step: the damping shrinks by up to 3 as the gain ratio
    nears 1, to no less than `floor` (DAMPING_FLOOR; the growth factor starts again at 2)."""
    ratio = (cost - trial_cost) / (predicted + damping * damping_term)
    excess = 2.0 * ratio - 1.0
    return max(damping * max(1.0 / 3.0, 1.0 - excess * excess * excess), floor)


@njit(**INLINED_FAST)
def damping_raised(damping, growth, least):
    """Nielsen's rule after a rejected step: (damping, growth), both growing geometrically, the
    damping to at least `least` (DAMPING_REJECTED)."""
    return max(damping * growth, least), 2.0 * growth


@njit(**INLINED_FAST)
def attempt(upper, gradient, damping, cost, implausible, converged, converged_implausible):
    """One attempt at a pose with sum of squares `cost`, normal matrix `upper` and gradient:
    (whether the damped matrix is positive definite, the damped step, the model's decrease terms
    (`model_decrease`), and whether the pose is a minimum: below rounding, the model's first
    term says so, to `converged` (CONVERGED) of the cost, or `converged_implausible` for a sum of
    squares above `implausible`). The step and the rest are meaningless unless the first is true."""
    solved, step = damped_step(upper, gradient, 1.0 + damping)
    predicted, damping_term = model_decrease(upper, gradient, step)
    tolerance = converged_implausible if cost > implausible else converged
    return solved, step, predicted, damping_term, solved & (predicted <= tolerance * cost)


# 4. The stopping tests that need more than the cost: screening and the basins of known minima.


@njit(**INLINED_FAST)
def screened_out(cost, predicted, damping, damping_term, screen, fraction):
    """Whether a start with sum of squares `cost`, whose first attempt solved its damped step
    with the decrease terms given (`attempt`), is not to be refined: the model's decrease there
    is at most `fraction` (SCREEN_DECREASE) of the cost and its minimum exceeds `screen` (SCREEN)."""
    # The model's decrease at the damped step: g^T step + damping step^T diag(J^T J) step.
    decrease = predicted + damping * damping_term
    return (decrease <= fraction * cost) & (cost - decrease > screen)


@njit(**INLINED_FAST)
def screened_start(pixel_upper, pixel_gradient, pixel_cost, damping, screen, fraction):
    """`screened_out` for a start by the model of the points' rows alone (their normal matrix,
    21-tuple, gradient and sum of squares): what the prior adds can only raise the minimum
    (SCREEN's note). Without a prior it is the whole model."""
    solved, step = damped_step(pixel_upper, pixel_gradient, 1.0 + damping)
    predicted, damping_term = model_decrease(pixel_upper, pixel_gradient, step)
    return solved & screened_out(pixel_cost, predicted, damping, damping_term, screen, fraction)


# 5. The loop.


@njit(cache=True, fastmath=FAST, error_model="numpy")
def refine(
    rotation,
    position,
    world,
    points,
    fx,
    fy,
    cx,
    cy,
    d,
    distorted,
    work,
    implausible,
    screen,
    known,
    minimum,
    centre,
    prior,
    tuning,
):
    """Levenberg-Marquardt from (rotation, position), in place, on `evaluate`'s cost plus the
    gravity prior's (`gravity_residual`; `NO_PRIOR` for none): world (K, 3), points (K, 2),
    camera fx, fy, cx, cy, lens coefficients d and whether it distorts; `work` from
    `workspace(2 K + PRIOR_ROWS)`. The stopping tests of the module's docstring, in order: `implausible` is
    the sum of squares above which a minimum is located loosely, `screen` `screened_out`'s
    bound (+inf for none), and `minimum` the known minimum (rotation 9-tuple, position, sum of
    squares, normal matrix as `normal_equations`' 21-tuple) whose basin stops the refinement
    when `known`; `centre`, the target's centre, scales the basin's position tolerance; `tuning`
    the tunables (`options.RefineOptions.kernel`: the iterations, attempts, damping and
    convergence tests; `implausible` and `screen` come already scaled).

    Returns the final sum of squares: +inf if the start has a point behind the camera, is not
    finite or is screened out, -1 when the refinement joined the known minimum's basin; and with
    it the normal matrix J^T J at the final pose, as a 21-tuple (zeros after +inf or -1)."""
    jacobian, residual, trial_jacobian, trial_residual, trial_rotation, trial_position = work[:6]
    known_q, known_t, known_cost, known_upper = minimum
    rows = 2 * world.shape[0]
    pixel_cost, front = evaluate(rotation, position, world, points, fx, fy, cx, cy, d, distorted, jacobian, residual)
    cost = pixel_cost + evaluate_prior(rotation, prior, jacobian, residual, rows)
    if not front or not math.isfinite(cost):
        return np.inf, NO_NORMAL
    least, floor = tuning[AT_DAMPING_REJECTED], tuning[AT_DAMPING_FLOOR]
    converged_at, loosely = tuning[AT_CONVERGED], tuning[AT_CONVERGED_IMPLAUSIBLE]
    damping, growth = tuning[AT_DAMPING_START], 2.0
    upper, gradient = normal_equations(jacobian, residual)
    fresh = True
    for iteration in range(int(tuning[AT_ITERATIONS])):
        if cost < tuning[AT_EXACT_COST]:
            break
        if not fresh:
            upper, gradient = normal_equations(jacobian, residual)
            fresh = True
        accepted = converged = False
        for tried in range(int(tuning[AT_ATTEMPTS])):
            solved, step, predicted, damping_term, converged = attempt(
                upper, gradient, damping, cost, implausible, converged_at, loosely
            )
            if not solved:
                damping, growth = damping_raised(damping, growth, least)
                continue
            if converged:
                break
            if iteration == 0 and tried == 0:
                pixel_upper, pixel_gradient = normal_equations(jacobian[:rows], residual[:rows])
                if screened_start(pixel_upper, pixel_gradient, pixel_cost, damping, screen, tuning[AT_SCREEN_DECREASE]):
                    return np.inf, NO_NORMAL
            rotate_left(-step[0], -step[1], -step[2], rotation, trial_rotation)
            for k in range(3):
                trial_position[k] = position[k] - step[3 + k]
            trial_cost, trial_front = evaluate(
                trial_rotation,
                trial_position,
                world,
                points,
                fx,
                fy,
                cx,
                cy,
                d,
                distorted,
                trial_jacobian,
                trial_residual,
            )
            trial_cost += evaluate_prior(trial_rotation, prior, trial_jacobian, trial_residual, rows)
            if trial_front and trial_cost < cost:
                damping, growth = damping_kept(damping, cost, trial_cost, predicted, damping_term, floor), 2.0
                accepted = True
                break
            damping, growth = damping_raised(damping, growth, least)
        if converged or not accepted:
            break
        _copy_pose(trial_rotation, trial_position, rotation, position)
        jacobian, trial_jacobian = trial_jacobian, jacobian
        residual, trial_residual = trial_residual, residual
        cost = trial_cost
        fresh = False
        if known and in_basin(
            cost,
            rows9(rotation),
            (position[0], position[1], position[2]),
            known_q,
            known_t,
            known_cost,
            known_upper,
            centre,
        ):
            return -1.0, NO_NORMAL
    if not fresh:
        upper, gradient = normal_equations(jacobian, residual)
    return cost, upper
