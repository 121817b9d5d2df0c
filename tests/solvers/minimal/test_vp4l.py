"""Sections IV-V (solvers/vp4l.py): basic V-P4L, V-P4L-DH 2D and 3D, Algorithm 1."""

import numpy as np
import pytest
from hypothesis import given

import vlcpose
from vlcpose.sim import observe, orientation_errors, random_scenes, table2_luminaire, table3_camera
from vlcpose.solvers.minimal.vp4l_height import search_grids

from ...conftest import position_error, rotation_error, scenes

EXACT = 1e-9


def _solve_exact(s, method, **options):
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire, method=method, **options)
    assert np.all(result.status == "ok"), f"seed {s.seed}: {result.status}"
    return result


@given(scenes(tilted=False, distorted=True))
def test_basic_is_exact_on_level_luminaires(s):
    result = _solve_exact(s, "vp4l-basic")
    assert position_error(result, s).max() < EXACT, f"seed {s.seed}"
    assert rotation_error(result, s).max() < EXACT, f"seed {s.seed}"
    assert result.reprojection_rms.max() < 1e-6


@given(scenes(tilted=True, distorted=True))
def test_dh_2d_is_exact_on_tilted_luminaires_with_height_known(s):
    result = _solve_exact(s, "vp4l-dh", camera_height=s.poses.position[:, 2])
    assert position_error(result, s).max() < EXACT, f"seed {s.seed}"
    assert rotation_error(result, s).max() < EXACT, f"seed {s.seed}"


@given(scenes(tilted=True))
def test_dh_3d_finds_the_height_within_the_final_step(s):
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire, method="vp4l-dh")
    good = result.ok
    height_error = np.abs(result.pose.position[:, 2] - s.poses.position[:, 2])
    assert np.all(height_error[good] <= 0.01 + 1e-12), f"seed {s.seed}"
    # The returned pose is the 2D solution at the searched height (Algorithm 1, line 29).
    at_height = vlcpose.solve(
        s.pixels, s.camera, s.luminaire, method="vp4l-dh", camera_height=result.pose.position[:, 2]
    )
    np.testing.assert_allclose(at_height.pose.rotation, result.pose.rotation, atol=1e-12)
    np.testing.assert_allclose(at_height.pose.position, result.pose.position, atol=1e-12)


def test_dh_3d_search_rarely_fails_and_flags_every_failure():
    lum = table2_luminaire(0.4, 30.0)
    s = random_scenes(3000, luminaire=lum, seed=21)
    result = vlcpose.solve(s.pixels, s.camera, lum, method="vp4l-dh")
    height_error = np.abs(result.pose.position[:, 2] - s.poses.position[:, 2])
    assert result.ok.mean() > 0.97
    assert np.all(height_error[result.ok] <= 0.01 + 1e-12)
    assert np.all(position_error(result, s)[result.ok] < 0.05)


@given(scenes())
def test_algorithm_1_dispatches_by_levelness(s):
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire, method="vp4l")
    expected = "vp4l-basic" if s.luminaire.is_level else "vp4l-dh"
    direct = vlcpose.solve(s.pixels, s.camera, s.luminaire, method=expected)
    np.testing.assert_array_equal(result.pose.position, direct.pose.position)
    np.testing.assert_array_equal(result.status, direct.status)


@given(scenes(count=5))
def test_batch_equals_per_scene(s):
    for method in vlcpose.SOLVERS:
        batch = vlcpose.solve(s.pixels, s.camera, s.luminaire, method=method)
        for i in range(len(s)):
            one = vlcpose.solve(s.pixels[i], s.camera, s.luminaire, method=method)
            np.testing.assert_allclose(one.pose.rotation, batch.pose.rotation[i], atol=1e-12)
            np.testing.assert_allclose(one.pose.position, batch.pose.position[i], atol=1e-12)
            assert one.status == batch.status[i] and one.ok == batch.ok[i]


def test_basic_on_a_tilted_luminaire_says_not_level():
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(50, luminaire=lum, seed=3)
    result = vlcpose.solve(s.pixels, s.camera, lum, method="vp4l-basic")
    assert np.all(result.status != "ok") and not result.ok.any()
    assert np.all(np.isin(result.status, ["not-level", "behind-camera"]))


def test_basic_uses_a_known_height_as_algorithm_1_line_15():
    s = random_scenes(20, seed=4)
    heights = s.poses.position[:, 2] + 0.25
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire, method="vp4l-basic", camera_height=heights)
    np.testing.assert_array_equal(result.pose.position[:, 2], heights)


def test_search_grids_follow_equations_35_and_36():
    grid, offsets = search_grids(3.0, (0.10, 0.01))
    assert grid.size == 31 and grid[0] == 0.0 and grid[-1] == pytest.approx(3.0)
    assert offsets[0].size == 19
    assert offsets[0][0] == pytest.approx(-0.09) and offsets[0][-1] == pytest.approx(0.09)
    # The paper's count: 31 + 19 = 50 evaluations of Delta G.
    assert grid.size + offsets[0].size == 50


# --- Statistical tier: the paper's Table II set-up, 2 px noise averaged over 20 images. ---


def _monte_carlo(width, tilt, method, runs=4000, seed=0, **options):
    lum = table2_luminaire(width, tilt)
    s = random_scenes(runs, luminaire=lum, seed=seed)
    pixels = observe(s.pixels, 2.0, 20, seed=seed + 1)
    result = vlcpose.solve(pixels, s.camera, lum, method=method, **options)
    return result, s


def test_vp4l_level_mean_error_is_in_the_range_of_fig_3a():
    result, s = _monte_carlo(0.40, 0.0, "vp4l")
    mean_cm = 100 * np.mean(position_error(result, s))
    # Fig. 3(a), 3D localisation at tilt 0: about 10 cm. Seed 0, 4000 runs: 8.88 cm (seeds 0-9:
    # 8.86-9.11); the band holds them with 4 % to spare and fails a 10 % change.
    assert 8.4 < mean_cm < 9.5, f"mean E_P {mean_cm:.2f} cm (seed 0)"
    # The worst axis's mean orientation error: 1.05 degrees (seeds 0-9: 1.05-1.08).
    worst = np.degrees(orientation_errors(result.pose, s.poses)).mean(axis=0).max()
    assert 0.95 < worst < 1.15, f"mean E_O {worst:.3f} deg (seed 0)"


# Seed 0, 4000 runs, against seeds 0-9: the mean error of the poses it trusts, 9.07 cm at 10
# degrees (9.07-9.44), 9.47 at 20 (9.47-9.95), 10.26 at 40 (9.84-10.36); the share it trusts,
# 0.986 (0.984-0.991), 0.970 (0.962-0.970), 0.866 (0.857-0.871). Each band holds every seed's
# figure and fails a 10 % change of seed 0's.
@pytest.mark.parametrize(
    "tilt, error_band, ok_band",
    [(10.0, (8.6, 9.8), (0.975, 1.0)), (20.0, (9.0, 10.3), (0.95, 0.985)), (40.0, (9.4, 10.8), (0.83, 0.90))],
)
def test_vp4l_dh_stays_below_fig_3a_bound_when_tilted(tilt, error_band, ok_band):
    result, s = _monte_carlo(0.40, tilt, "vp4l")
    errors = 100 * position_error(result, s)
    mean_cm = np.mean(errors[result.ok])
    # Fig. 3(a): V-P4L-DH below 17 cm at every tilt; we hold the poses it trusts to that and to
    # our own figure.
    assert mean_cm < 17.0 and error_band[0] < mean_cm < error_band[1], f"tilt {tilt}: {mean_cm:.2f} cm (seed 0)"
    # The share the search leaves unflagged falls with the tilt.
    assert ok_band[0] < result.ok.mean() <= ok_band[1], f"tilt {tilt}: ok {result.ok.mean():.3f} (seed 0)"


def test_basic_on_tilted_luminaire_degrades_as_fig_3a():
    level, s0 = _monte_carlo(0.40, 0.0, "vp4l-basic")
    tilted, s40 = _monte_carlo(0.40, 40.0, "vp4l-basic")
    # Seed 0: 18.7 times the level error at 40 degrees (seeds 0-9: 18.3-18.8).
    ratio = np.nanmean(position_error(tilted, s40)) / np.nanmean(position_error(level, s0))
    assert 17.0 < ratio < 20.4, f"{ratio:.2f} (seed 0)"


# --- Curated cases. ---


def test_table3_experiment_geometry_is_exact():
    lum = vlcpose.Luminaire(np.array([[0, 0, 175], [0, 40, 175], [40, 40, 175], [40, 0, 175]]) / 100)
    s = random_scenes(200, table3_camera(), lum, seed=5, room=(0.5, 0.5, 1.75), height_range=(0.2, 0.35))
    result = _solve_exact(s, "vp4l")
    assert position_error(result, s).max() < EXACT


def test_tiny_luminaire_is_exact():
    lum = vlcpose.Luminaire.rectangle(0.02, 0.01, (2.5, 2.5, 3.0), tolerance=1e-4)
    s = random_scenes(100, luminaire=lum, seed=6)
    result = _solve_exact(s, "vp4l")
    assert position_error(result, s).max() < EXACT
    assert rotation_error(result, s).max() < EXACT


def test_grazing_view_is_degenerate_not_a_pose():
    lum = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0))
    camera = vlcpose.sim.table2_camera()
    # A camera level with the luminaire sees it as a line.
    pose = vlcpose.Pose(
        vlcpose.sim.look_at(np.array([[0.0, 2.5, 3.0]]), np.array([[2.5, 2.5, 3.0]]), np.zeros(1))[0],
        np.array([0.0, 2.5, 3.0]),
    )
    pixels = camera.project(pose.world_to_camera(lum.vertices_world))
    with pytest.raises(vlcpose.DegenerateGeometryError):
        vlcpose.solve(pixels, camera, lum)
    s = random_scenes(3, luminaire=lum, seed=8)
    batch = np.concatenate((s.pixels, pixels[None]))
    result = vlcpose.solve(batch, camera, lum)
    assert list(result.status) == ["ok", "ok", "ok", "degenerate"]
    assert np.isnan(result.pose.position[3]).all() and np.isfinite(result.pose.position[:3]).all()


def test_mirrored_vertex_order_is_never_ok_and_is_named():
    for tilt in (0.0, 20.0):
        lum = table2_luminaire(0.4, tilt)
        s = random_scenes(500, luminaire=lum, seed=9)
        for method in ("ml", "vp4l"):
            result = vlcpose.solve(s.pixels[:, [0, 3, 2, 1]], s.camera, lum, method=method, check_mirror=True)
            assert not result.ok.any()
            assert np.mean(result.status == "mirrored") > 0.98, (tilt, method)
        unchecked = vlcpose.solve(s.pixels[:, [0, 3, 2, 1]], s.camera, lum, check_mirror=False)
        assert not unchecked.ok.any() and not np.any(unchecked.status == "mirrored")
