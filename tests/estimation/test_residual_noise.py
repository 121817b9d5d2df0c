"""The noise a fit's residuals show and a covariance restated at it (estimation/residual_noise.py),
as several luminaires' poses in a stream are stated."""

import numpy as np
import pytest

import vlcpose
from vlcpose.estimation.residual_noise import at_residual_noise, residual_sigma_px
from vlcpose.model import rotation as rot
from vlcpose.sim.ceiling import ceiling_scenes


def _nees(result, scenes, covariance):
    omega = rot.to_rotvec(result.pose.rotation @ np.swapaxes(scenes.poses.rotation, -1, -2))
    error = np.concatenate((omega, result.pose.position - scenes.poses.position), axis=-1)
    return np.einsum("ni,nij,nj->n", error, np.linalg.inv(covariance), error)


def test_the_residual_sigma_is_the_fits_sum_of_squares_over_its_degrees_of_freedom():
    scenes = ceiling_scenes(3, in_view=2, seed=4)
    noisy = scenes.pixels + np.random.default_rng(5).normal(0, 0.2, scenes.pixels.shape)
    result = vlcpose.solve_points(noisy, scenes.camera, scenes.world, sigma_px=0.2)
    seen = np.isfinite(noisy[..., 0])
    for n in range(3):
        points = result.pose[n].world_to_camera(scenes.world[seen[n]])
        residuals = scenes.camera.project(points) - noisy[n][seen[n]]
        expected = np.sqrt(np.sum(residuals**2) / (2 * seen[n].sum() - 6))
        assert residual_sigma_px(result.reprojection_rms[n], seen[n].sum()) == pytest.approx(expected, rel=1e-9)
    assert np.isnan(residual_sigma_px(0.3, 3))  # three points fit exactly: nothing left to show noise


@pytest.mark.parametrize("seed", [7, 8])
def test_a_covariance_at_the_residuals_noise_is_honest_where_the_given_sigma_is_not(seed):
    """Seeded Monte Carlo, 400 scenes of four panels (K = 16, 26 residual degrees of freedom) at
    0.03 px, solved at 0.1 px: the given sigma's NEES averages 6 (0.03 / 0.1)^2 = 0.54; restated
    at the residuals' noise it averages 6 and its mean squared sigma is the true one. Over seeds
    0-9 the restated NEES mean was 5.88-6.37 (the t's mean is 6, its spread over 400 scenes
    +-0.3) and the mean of sigma_hat^2 0.97-1.01 of the truth's; 93 % of poses (0.91-0.95) within
    the chi-square's 95 % ellipsoid, as the t predicts (module docstring). Seeds 7 and 8 give 6.34
    and 6.37; without the t's factor nu / (nu - 2) 6.87 and 6.90, outside 5.6-6.6."""
    scenes = ceiling_scenes(400, in_view=4, seed=seed)
    noisy = scenes.pixels + np.random.default_rng(seed).normal(0, 0.03, scenes.pixels.shape)
    result = vlcpose.solve_points(noisy, scenes.camera, scenes.world, sigma_px=0.1)
    seen = np.isfinite(noisy[..., 0]).sum(axis=1)
    restated = at_residual_noise(result, 0.1, seen)
    assert result.ok.all(), f"seed {seed}"
    given, own = _nees(result, scenes, result.covariance), _nees(result, scenes, restated.covariance)
    assert given.mean() < 1.0, f"seed {seed}"
    assert 5.6 < own.mean() < 6.6, f"seed {seed}: {own.mean()}"
    assert 0.88 < np.mean(own <= 12.5916) < 0.97, f"seed {seed}"
    assert np.mean(residual_sigma_px(result.reprojection_rms, seen) ** 2) == pytest.approx(0.03**2, rel=0.06)
    np.testing.assert_array_equal(restated.pose.position, result.pose.position)
    np.testing.assert_array_equal(restated.status, result.status)


def test_a_fit_with_two_residual_degrees_of_freedom_or_fewer_keeps_its_covariance():
    scenes = ceiling_scenes(2, in_view=1, seed=2)
    noisy = scenes.pixels + np.random.default_rng(3).normal(0, 0.05, scenes.pixels.shape)
    result = vlcpose.solve_points(noisy, scenes.camera, scenes.world, sigma_px=0.1)
    restated = at_residual_noise(result, 0.1, np.isfinite(noisy[..., 0]).sum(axis=1))
    np.testing.assert_array_equal(restated.covariance, result.covariance)
