"""The starts of a luminaire (solvers/luminaire_starts.py): their cost, and the P3P starts of a
luminaire seen edge-on, where Section III fails."""

import numpy as np
import pytest

import vlcpose
from vlcpose.estimation.bounds import position_rms
from vlcpose.model import rotation as rot
from vlcpose.sim import observe, random_scenes, table2_luminaire
from vlcpose.solvers.optim import luminaire_model, residuals

from ...conftest import position_error

EXACT = 1e-9


def test_cost_only_evaluation_matches_the_full_one():
    s = random_scenes(20, seed=41)
    pixels = observe(s.pixels, 1.0, 1, seed=42)
    full_jacobian, full_residual = np.empty((8, 6)), np.empty(8)
    for i in range(20):
        args = (
            s.poses.rotation[i],
            s.poses.position[i],
            s.luminaire.vertices_world,
            pixels[i],
            s.camera.fx,
            s.camera.fy,
            s.camera.cx,
            s.camera.cy,
            s.camera.coefficients,
            False,
        )
        cost, front = residuals.evaluate(*args, full_jacobian, full_residual)
        cost_only, front_only = luminaire_model.pose_cost(
            tuple(s.poses.rotation[i].ravel()),
            tuple(s.poses.position[i]),
            tuple(s.luminaire.vertices_world.ravel()),
            tuple(pixels[i].ravel()),
            *args[4:],
        )
        # Two compiled functions: the same sum to rounding (LLVM may contract it differently).
        assert cost_only == pytest.approx(cost, rel=1e-12) and front_only == front
        assert cost == pytest.approx(np.sum(full_residual**2), rel=1e-12)


def _edge_on(pixels, camera, luminaire):
    """Which scenes Section III cannot reconstruct: for noise-free scenes of `random_scenes`,
    those seen within 0.1 degree of edge-on."""
    return np.flatnonzero(np.isnan(vlcpose.luminaire_in_camera(pixels, camera, luminaire).normal_camera).any(axis=1))


def test_a_luminaire_seen_edge_on_gets_its_exact_pose():
    lum = table2_luminaire(0.4, 40.0)
    s = random_scenes(20_000, luminaire=lum, seed=70)
    edge = _edge_on(s.pixels, s.camera, lum)
    assert len(edge) >= 10, "seed 70"
    with pytest.raises(vlcpose.DegenerateGeometryError, match="edge-on"):
        vlcpose.luminaire_in_camera(s.pixels[edge[0]], s.camera, lum)
    result = vlcpose.solve(s.pixels[edge], s.camera, lum)
    # A second minimum within the chi-square limit at 1 px makes a few of them ambiguous.
    assert set(result.status) <= {"ok", "ambiguous"} and result.ok.mean() > 0.8, "seed 70"
    assert np.max(np.linalg.norm(result.pose.position - s.poses.position[edge], axis=1)) < EXACT
    assert np.max(rot.angle_between(result.pose.rotation, s.poses.rotation[edge])) < EXACT
    for k, i in enumerate(edge[:3]):
        one = vlcpose.solve(s.pixels[i], s.camera, lum)
        assert one.status == result.status[k]
        np.testing.assert_allclose(one.pose.position, result.pose.position[k], rtol=1e-12, atol=1e-12)


def test_edge_on_poses_under_the_table_ii_noise_are_within_the_bound():
    # bench_accuracy's 40-degree condition: there Section III fails on 0.3 % of the scenes,
    # which PoseLib solves at the bound, and so does "ml". From the planar branches alone, 9 of
    # these 10,000 had no start with every vertex in front and no pose: P3P's starts give them one.
    lum = table2_luminaire(0.4, 40.0)
    sigma = 0.45
    s = random_scenes(10_000, luminaire=lum, seed=71)
    pixels = observe(s.pixels, sigma, 1, seed=72)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=sigma)
    assert not (result.status == "degenerate").any(), "seed 71"
    edge = _edge_on(pixels, s.camera, lum)
    assert len(edge) >= 10, "seed 71"
    assert result.ok[edge].mean() > 0.8, "seed 71"
    bound = position_rms(vlcpose.crlb(s.camera, lum, s.poses, sigma))
    error = position_error(result, s)
    ok = edge[result.ok[edge]]
    assert np.all(error[ok] < 3 * bound[ok]), "seed 71"
    # An ambiguous one's best pose can be at the wrong end of the luminaire, its alternative at
    # the right one.
    ambiguous = edge[result.status[edge] == "ambiguous"]
    alternative = np.linalg.norm(result.alternative.position[ambiguous] - s.poses.position[ambiguous], axis=1)
    assert np.all(np.minimum(error[ambiguous], alternative) < 3 * bound[ambiguous]), "seed 71"
