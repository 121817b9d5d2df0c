"""A minimum's verdict: its residual against the chi-square bound at the pixel noise (with the
prior's degrees of freedom), and its position's standard deviation against its distance (`assessed`)."""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from ... import status
from ...jit.flags import INLINED
from .residuals import prior_cost, rows9

# A minimum whose sum of squares exceeds IMPLAUSIBLE times the chi-square limit is never
# returned as ok nor makes a scene ambiguous: `refinement.refine` locates it loosely.
IMPLAUSIBLE = 4.0


# A pose whose position standard deviation exceeds this fraction of its distance to the
# luminaire is "uncertain": the reprojection is then far from linear over the error ellipsoid,
# and at 4 px the poses past it include every one more than 5 times the Cramer-Rao bound off.
MAX_RELATIVE_DEVIATION = 0.1


@functools.lru_cache(maxsize=64)
def chi_square_quantile(probability: float, dof: int) -> float:
    """The upper quantile q of the chi-square law with an even number `dof` of degrees of
    freedom (the residuals less the pose's six parameters: 2 for a luminaire's 8, 2K - 6 for K
    points): P(X > q) = `probability`. For dof = 2k, P(X > q) = exp(-q / 2) times the sum over
    j < k of (q / 2)^j / j!: q = -2 ln(probability) for 2 degrees of freedom, found by bisection
    for more, 0 for none (no test)."""
    k = dof // 2
    if k <= 1:
        return -2.0 * math.log(probability) if k == 1 else 0.0

    def log_tail(y):
        """ln P(X > 2 y)."""
        term = total = 1.0
        for j in range(1, k):
            term *= y / j
            total += term
        return math.log(total) - y

    target, low, high = math.log(probability), 0.0, 1.0
    while log_tail(high) > target:
        low, high = high, 2.0 * high
    for _ in range(200):
        middle = 0.5 * (low + high)
        if middle in (low, high):
            break
        low, high = (middle, high) if log_tail(middle) > target else (low, middle)
    return 2.0 * high


# No gravity prior, for any batch (`refinement.prior_of`); never written.
NO_PRIORS = np.zeros((0, 4))


def prior_dof(priors) -> int:
    """The degrees of freedom the gravity prior adds to the chi-square tests: a direction's two,
    or none."""
    return 2 if priors.shape[0] > 0 else 0


@njit(**INLINED)
def assessed_status(code, rms, diagonal, position, covariance, n, centre, max_reprojection):
    """`settle`'s status for scene n with assessment.assess's rules (every minimum is finite
    and in front by construction): "inconsistent" when the reprojection RMS `rms` exceeds
    `max_reprojection` times the image's `diagonal`, pixels; "uncertain" when the position's
    standard deviation exceeds MAX_RELATIVE_DEVIATION of its distance to the target's centre."""
    if code == status.OK and not rms <= max_reprojection * diagonal:
        code = status.INCONSISTENT
    # The position's standard deviation (root of the covariance's position trace) over the
    # camera's distance to the target's centre.
    spread = covariance[n, 3, 3] + covariance[n, 4, 4] + covariance[n, 5, 5]
    distance2 = (
        (position[n, 0] - centre[0]) ** 2 + (position[n, 1] - centre[1]) ** 2 + (position[n, 2] - centre[2]) ** 2
    )
    if code == status.OK and not math.sqrt(spread / distance2) <= MAX_RELATIVE_DEVIATION:
        code = status.UNCERTAIN
    return code


@njit(**INLINED)
def pixel_cost(cost, rotation, n, prior):
    """The points' share of the sum of squares `cost` of scene n's pose (rotation (N, 3, 3)),
    the gravity prior's taken out: what the reprojection RMS is made of."""
    return max(cost - prior_cost(rows9(rotation[n]), prior), 0.0)


@njit(cache=True, error_model="numpy", _nrt=False)
def assessed(code, cost, points, rotation, position, covariance, n, centre, max_reprojection, prior):
    """`assessed_status` for scene n of a luminaire's four vertices, points (N, 4, 2), whose
    image diagonal is the longer of its quadrilateral's; and the reprojection RMS, pixels (the
    points' alone: `pixel_cost`)."""
    rms = math.sqrt(0.25 * pixel_cost(cost, rotation, n, prior))
    diagonal = math.sqrt(
        max(
            (points[n, 2, 0] - points[n, 0, 0]) ** 2 + (points[n, 2, 1] - points[n, 0, 1]) ** 2,
            (points[n, 3, 0] - points[n, 1, 0]) ** 2 + (points[n, 3, 1] - points[n, 1, 1]) ** 2,
        )
    )
    return assessed_status(code, rms, diagonal, position, covariance, n, centre, max_reprojection), rms
