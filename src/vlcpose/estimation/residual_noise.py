"""The pixel noise a pose's own residuals show (the a-posteriori standard deviation of unit
weight), and a result's covariance restated at it.

A solve of K points fits 2K coordinates with 6 parameters: the squared residuals, summed, are
sigma^2 times a chi-square of 2K - 6 degrees of freedom at the pose's true noise sigma. So
sigma_hat^2 = K rms^2 / (2K - 6) estimates it from the fit alone (rms the per-point reprojection
RMS that `PoseResult` gives), where no one knows beforehand how sharp the corners a detector found
are. Several luminaires in view give it enough degrees of freedom to lean on (four panels: 26, a
relative spread of sqrt(1 / 52) = 14 % in sigma_hat); one luminaire's corners give 2, too few.
The covariance of a maximum-likelihood pose scales with sigma^2, so restating it is one factor.
With sigma estimated, the pose's error follows a Student t of nu = 2K - 6 degrees of freedom at
scale sigma_hat, whose covariance is sigma_hat^2 nu / (nu - 2): the factor is
(sigma_hat / sigma)^2 nu / (nu - 2), so that the normalised error averages 6 as a known sigma's
does; its tails are the t's: at four panels (nu = 26) 93 % of poses fall within the chi-square's
95 % ellipsoid (NEES 12.6), 95 % within NEES 13.7 (6 (nu - 2) / nu times F(6, nu)'s 95 % quantile).
The statuses stay those the solve's own sigma gave (its chi-square tests).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .result import PoseResult

# The pose's degrees of freedom: rotation and position.
POSE_DOF = 6


def residual_sigma_px(reprojection_rms, seen):
    """The pixel noise's standard deviation that the residuals show, sqrt(K rms^2 / (2K - 6)).

    reprojection_rms: float or (N,), pixels: the per-point RMS of the fit (`PoseResult`'s).
    seen: int or (N,): K, the points the fit used.

    Returns a float or (N,), pixels; NaN where 2K <= 6 (no residual degree of freedom) or the
    RMS is NaN.

    >>> round(float(residual_sigma_px(0.02, 16)), 5)
    0.01569
    """
    rms = np.asarray(reprojection_rms, float)
    count = np.asarray(seen, float)
    dof = 2.0 * count - POSE_DOF
    with np.errstate(invalid="ignore", divide="ignore"):
        sigma = np.where(dof > 0, np.sqrt(count * rms**2 / dof), np.nan)
    return float(sigma) if sigma.ndim == 0 else sigma


def at_residual_noise(result: PoseResult, sigma_px: float, seen) -> PoseResult:
    """`result` (solved at pixel noise `sigma_px`, K = `seen` points, int or (N,)) with its
    covariance and its alternative's restated at the noise its residuals show, as the module
    docstring derives; one scene or a batch. A scene of 2K - 6 <= 2 residual degrees of freedom
    (whose t has no covariance: one luminaire's corners) keeps its own. Everything else is the
    result's.

    >>> import numpy as np, vlcpose
    >>> from vlcpose.sim.ceiling import ceiling_scenes
    >>> scenes = ceiling_scenes(1, in_view=4, seed=3)
    >>> noisy = scenes.pixels[0] + np.random.default_rng(0).normal(0, 0.02, scenes.pixels[0].shape)
    >>> result = vlcpose.solve_points(noisy, scenes.camera, scenes.world, sigma_px=0.1)
    >>> rescaled = at_residual_noise(result, 0.1, 16)
    >>> ratio = np.sqrt(rescaled.covariance[3, 3] / result.covariance[3, 3])
    >>> bool(0.1 < ratio < 0.3)  # the residuals show about 0.02 px, not 0.1
    True
    """
    sigma = residual_sigma_px(result.reprojection_rms, seen)
    dof = 2.0 * np.asarray(seen, float) - POSE_DOF
    with np.errstate(invalid="ignore", divide="ignore"):
        t_covariance = (np.nan_to_num(sigma) / sigma_px) ** 2 * dof / (dof - 2.0)
    factor = np.where(np.isfinite(sigma) & (dof > 2.0), t_covariance, 1.0)

    def scaled(covariance):
        return None if covariance is None else covariance * factor[..., None, None]

    return dataclasses.replace(
        result,
        covariance=scaled(result.covariance),
        alternative_covariance=scaled(result.alternative_covariance),
    )
