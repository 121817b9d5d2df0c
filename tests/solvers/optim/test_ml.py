"""The maximum-likelihood solver (solvers/ml.py) and absolute orientation (solvers/absolute_orientation.py)."""

import math

import numpy as np
import pytest
from hypothesis import given

import vlcpose
from vlcpose.estimation.bounds import position_rms
from vlcpose.model import rotation as rot
from vlcpose.sim import observe, random_scenes, record, table2_camera, table2_luminaire
from vlcpose.solvers.optim import ml, verdict

from ...conftest import position_error, rotation_error, scenes

EXACT = 1e-9


@given(scenes(distorted=True))
def test_ml_and_absolute_are_exact_on_noise_free_scenes(s):
    for method in ("ml", "absolute"):
        result = vlcpose.solve(s.pixels, s.camera, s.luminaire, method=method)
        assert position_error(result, s).max() < EXACT, f"{method}, seed {s.seed}"
        assert rotation_error(result, s).max() < EXACT, f"{method}, seed {s.seed}"


@given(scenes(distorted=True))
def test_every_start_that_reaches_the_truth_is_exact(s):
    # Refinement from the absolute pose, from V-P4L and from the truth itself lands on the truth.
    obs_result = vlcpose.solve(s.pixels, s.camera, s.luminaire, method="absolute")
    paper = vlcpose.solve(s.pixels, s.camera, s.luminaire, method="vp4l")
    for start in (obs_result.pose, paper.pose, s.poses):
        starts = (start.rotation[:, None].copy(), start.position[:, None].copy())
        rotation, position, *_ = ml.maximum_likelihood(
            starts, s.pixels, s.camera, s.luminaire.vertices_world, 1.0, 1e-6
        )
        ok = np.isfinite(position).all(axis=1)
        assert np.linalg.norm(position - s.poses.position, axis=1)[ok].max(initial=0) < EXACT, f"seed {s.seed}"


def _mirror_pose(s):
    """For a planar target, the pose turned by a half turn H about the plane's normal and moved
    to t' = C + H (C - t): it sees every vertex at -P^c, behind the camera, with identical ratios
    x/z, y/z, so the same pixels."""
    n = s.luminaire.order_normal
    half_turn = 2 * np.outer(n, n) - np.eye(3)
    centre = s.luminaire.center
    return half_turn @ s.poses.rotation, centre + (centre - s.poses.position) @ half_turn.T


def test_the_mirror_pose_behind_the_camera_is_rejected():
    # A refinement that ignored cheirality could end at the mirror pose (`_mirror_pose`).
    s = random_scenes(50, seed=31)
    mirror_rotation, mirror_position = _mirror_pose(s)
    mirror = vlcpose.Pose(mirror_rotation, mirror_position)
    vertices = np.broadcast_to(s.luminaire.vertices_world, (50, 4, 3))
    np.testing.assert_allclose(mirror.world_to_camera(vertices), -s.poses.world_to_camera(vertices), atol=1e-12)
    starts = (mirror_rotation[:, None].copy(), mirror_position[:, None].copy())
    _, position, _, _, _, codes = ml.maximum_likelihood(
        starts, s.pixels, s.camera, s.luminaire.vertices_world, 1.0, 1e-6
    )
    assert np.all(codes == vlcpose.status.DEGENERATE) and np.isnan(position).all()
    # Among the real starts the solution in front wins.
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire)
    assert result.ok.all() and position_error(result, s).max() < EXACT


def test_refinement_from_several_starts_keeps_the_one_in_front_and_counts_its_starts():
    s = random_scenes(20, seed=32)
    mirror_rotation, mirror_position = _mirror_pose(s)
    # The mirror first, then the truth: fewer starts than ml.STARTS, the unused ones never refined.
    starts = (
        np.stack([mirror_rotation, s.poses.rotation], axis=1),
        np.stack([mirror_position, s.poses.position], axis=1),
    )
    world = s.luminaire.vertices_world
    _, position, _, _, _, codes = ml.maximum_likelihood(starts, s.pixels, s.camera, world, 1.0, 1e-6)
    assert np.all(codes == vlcpose.status.OK)
    assert np.linalg.norm(position - s.poses.position, axis=1).max() < EXACT
    too_many = tuple(np.repeat(a[:, :1], ml.STARTS + 1, axis=1) for a in starts)
    with pytest.raises(vlcpose.VlcposeError, match="starts"):
        ml.maximum_likelihood(too_many, s.pixels, s.camera, world, 1.0, 1e-6)


def test_ml_reaches_the_cramer_rao_bound_and_its_covariance_matches_the_scatter():
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(4000, luminaire=lum, seed=32)
    sigma = 2.0 / np.sqrt(20)
    pixels = observe(s.pixels, sigma, 1, seed=33)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=sigma)
    bound = vlcpose.crlb(s.camera, lum, s.poses, sigma)
    error = position_error(result, s)
    ratio = np.sqrt(np.mean(error[result.ok] ** 2) / np.mean(position_rms(bound[result.ok]) ** 2))
    # 4000 scenes: the RMS ratio's sampling error is about 2 %.
    assert 0.93 < ratio < 1.07, f"RMS / CRLB = {ratio:.3f} (seed 32)"
    assert result.ok.mean() > 0.99


def test_covariance_matches_monte_carlo_scatter_of_one_scene():
    lum = table2_luminaire(0.4, 10.0)
    s = random_scenes(1, luminaire=lum, seed=34)
    sigma, runs = 0.5, 4000
    pixels = observe(np.repeat(s.pixels, runs, axis=0), sigma, 1, seed=35)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=sigma)
    truth = s.poses[0]
    omega = rot.to_rotvec(result.pose.rotation @ truth.rotation.T)
    deviation = np.column_stack((omega, result.pose.position - truth.position))
    scatter = np.cov(deviation.T)
    predicted = result.covariance.mean(axis=0)
    # Variances agree within sampling error (about 2.2 % for 4000 runs; 10 % allowed).
    np.testing.assert_allclose(np.diag(scatter), np.diag(predicted), rtol=0.10)
    bound = vlcpose.crlb(s.camera, lum, truth, sigma)
    np.testing.assert_allclose(np.diag(predicted), np.diag(bound), rtol=0.02)


def test_ambiguous_scene_carries_both_poses():
    # A small, distant, nearly fronto-parallel luminaire: the planar two-fold ambiguity is real.
    lum = vlcpose.Luminaire.rectangle(0.2, 0.2, (2.5, 2.5, 3.0))
    s = random_scenes(400, luminaire=lum, seed=36, height_range=(0.0, 0.3))
    pixels = observe(s.pixels, 2.0, 1, seed=37)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=2.0)
    ambiguous = result.status == "ambiguous"
    assert ambiguous.any()
    assert not result.ok[ambiguous].any()
    assert np.isfinite(result.alternative.position[ambiguous]).all()
    gap = np.linalg.norm(result.alternative.position - result.pose.position, axis=1)
    assert np.all(gap[ambiguous] > 1e-3)
    # Each well's figures: the second's covariance at it, its fit, and the pixels' likelihood
    # ratio of the two (at most 1: the pose is the better well; 1 for a merged valley's far end).
    assert np.isfinite(result.alternative_covariance[ambiguous]).all()
    assert np.isnan(result.alternative_covariance[~ambiguous]).all()
    ratio = np.exp(-2 * (result.alternative_reprojection_rms**2 - result.reprojection_rms**2) / 2.0**2)
    own = ambiguous & (result.alternative_likelihood < 1)
    assert own.any()
    np.testing.assert_allclose(result.alternative_likelihood[own], ratio[own], rtol=1e-9)
    assert np.all(result.alternative_likelihood[ambiguous] <= 1)


def test_single_calls_give_the_batch_rows_alternatives_included():
    # solve builds single results on a path of its own; they must be the batch's rows.
    lum = vlcpose.Luminaire.rectangle(0.2, 0.2, (2.5, 2.5, 3.0))
    s = random_scenes(60, luminaire=lum, seed=36, height_range=(0.0, 0.3))
    pixels = observe(s.pixels, 0.5, 1, seed=37)
    batch = vlcpose.solve(pixels, s.camera, lum, sigma_px=0.5)
    assert {"ambiguous", "ok", "uncertain"} <= set(batch.status)
    for i in range(len(pixels)):
        one = vlcpose.solve(pixels[i], s.camera, lum, sigma_px=0.5)
        assert one.status == batch.status[i] and one.ok == batch.ok[i], f"scene {i}"
        # Equal to rounding: the batch runs the same arithmetic in SIMD lanes (lockstep), which
        # the compiler may contract differently under fastmath.
        np.testing.assert_allclose(one.pose.position, batch.pose.position[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(one.pose.rotation, batch.pose.rotation[i], rtol=1e-12, atol=1e-12)
        scale = np.abs(batch.covariance[i]).max()  # entries near zero differ by rounding of the largest
        np.testing.assert_allclose(one.covariance, batch.covariance[i], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(one.alternative.position, batch.alternative.position[i], rtol=1e-12, atol=1e-12)
        assert one.reprojection_rms == pytest.approx(batch.reprojection_rms[i], rel=1e-9, abs=1e-12)
        assert not one.alternative.position.flags.writeable and not one.pose.rotation.flags.writeable


def test_sigma_px_is_checked():
    s = random_scenes(2, seed=38)
    with pytest.raises(vlcpose.VlcposeError, match="sigma_px"):
        vlcpose.solve(s.pixels, s.camera, s.luminaire, sigma_px=0.0)


def test_crlb_checks_its_arguments():
    s = random_scenes(2, seed=39)
    with pytest.raises(vlcpose.PoseError):
        vlcpose.crlb(s.camera, s.luminaire, "pose", 1.0)
    with pytest.raises(vlcpose.VlcposeError, match="sigma_px"):
        vlcpose.crlb(s.camera, s.luminaire, s.poses, -1.0)
    assert vlcpose.crlb(s.camera, s.luminaire, s.poses[0], 1.0).shape == (6, 6)


def test_poses_whose_error_bars_exceed_a_tenth_of_the_distance_are_uncertain_and_no_ok_pose_is_gross():
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(3000, luminaire=lum, seed=55)
    sigma = 4.0
    pixels = observe(s.pixels, sigma, 1, seed=56)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=sigma)
    spread = np.sqrt(np.trace(result.covariance[:, 3:, 3:], axis1=1, axis2=2))
    relative = spread / np.linalg.norm(result.pose.position - lum.center, axis=1)
    uncertain = result.status == "uncertain"
    assert uncertain.any() and not result.ok[uncertain].any()
    assert np.all(relative[uncertain] > verdict.MAX_RELATIVE_DEVIATION)
    assert np.all(relative[result.ok] <= verdict.MAX_RELATIVE_DEVIATION)
    # Gross failure as the issue defines it: beyond 5 times the scene's bound and beyond 5 cm.
    bound = position_rms(vlcpose.crlb(s.camera, lum, s.poses, sigma))
    error = position_error(result, s)
    assert not np.any(result.ok & (error > 5 * bound) & (error > 0.05)), "seed 55"
    # At the Table II noise nothing is that uncertain.
    quiet = vlcpose.solve(observe(s.pixels, 0.45, 1, seed=57), s.camera, lum, sigma_px=0.45)
    assert not np.any(quiet.status == "uncertain")


def test_a_refinement_past_a_saddle_is_followed_to_its_end_not_taken_for_a_second_minimum():
    # bench_accuracy's "tilt 20 Y, 20 cm, 0.45 px", scene 708 of seed 7000. The other planar
    # branch's refinement crawls to a saddle between the branches, leaves it, and reaches the
    # best minimum's basin after 31 iterations; cut at 30, it stopped inside the chi-square limit
    # and made the scene "ambiguous" with a pose that was no minimum.
    lum = table2_luminaire(0.2, 20.0)
    pixels = np.array(
        [
            [489.16324812450114, 218.00036971826404],
            [435.9703033491927, 162.44904960288963],
            [189.80250297043395, 390.7190424415972],
            [231.7126931403165, 432.5841011013894],
        ]
    )
    truth = np.array([0.535433427434473, 2.7098215955841214, 1.6588447984549646])
    result = vlcpose.solve(pixels, table2_camera(), lum, sigma_px=2 / np.sqrt(20))
    assert result.status == "ok"
    assert np.linalg.norm(result.pose.position - truth) < 0.05


def test_a_crawl_of_more_than_100_iterations_is_followed_to_its_end_too():
    # bench_accuracy's "tilt 20 Y, 40 cm, 4.0 px", scene 3458 of seed 12000: a refinement needs
    # more than 100 iterations past the saddle; cut at 100, its last pose lay inside the
    # chi-square limit, 2.8 m from the best minimum, and the scene was called "ambiguous".
    lum = table2_luminaire(0.4, 20.0)
    pixels = np.array(
        [
            [228.72451797415854, 172.46603699582934],
            [183.44780571209537, 231.13839679826023],
            [362.42499347437047, 371.0481128264334],
            [396.9961118758789, 309.62892660158275],
        ]
    )
    single = vlcpose.solve(pixels, table2_camera(), lum, sigma_px=4.0)
    batch = vlcpose.solve(np.stack([pixels] * 3), table2_camera(), lum, sigma_px=4.0)
    assert single.status == "uncertain"
    assert np.isnan(single.alternative.position).all()
    assert list(batch.status) == ["uncertain"] * 3


def test_chi_square_quantiles_of_even_degrees_of_freedom_have_the_upper_tail_asked():
    # For 2k degrees of freedom, P(X > q) is the Poisson probability of fewer than k events at
    # mean q / 2.
    def tail(q, dof):
        return sum(np.exp(-q / 2) * (q / 2) ** j / math.factorial(j) for j in range(dof // 2))

    assert verdict.chi_square_quantile(1e-6, 2) == -2.0 * np.log(1e-6)
    for dof in range(4, 22, 2):
        for probability in (1e-2, 1e-6, 1e-9):
            assert tail(verdict.chi_square_quantile(probability, dof), dof) == pytest.approx(probability, rel=1e-9)
    assert verdict.chi_square_quantile(1e-6, 0) == 0.0


def test_a_view_of_a_batch_runs_the_single_scene_code_the_build_compiled():
    # The mirror check re-solves one scene of a batch in the reversed order: a strided view. It
    # must reach the one compiled signature (contiguous), not compile a second at its first call.
    s = random_scenes(5, seed=50)
    view = s.pixels[:, [0, 3, 2, 1]][:, ::-1][0, ::-1]
    assert not view.flags.c_contiguous
    result = vlcpose.solve(view, s.camera, s.luminaire, check_mirror=False)
    assert result.status == vlcpose.solve(np.ascontiguousarray(view), s.camera, s.luminaire, check_mirror=False).status
    layouts = {str(signature[0]) for signature in ml._solve_one.signatures}
    assert layouts == {"array(float64, 3d, C)"}, layouts


def _merged_scene():
    """Noise-free pixels of a 40 x 20 cm panel tilted 30 degrees, seen from where the planar
    ambiguity's two wells have merged into one valley (the first frame of the tracking
    benchmark's tilted walk, recording seed 2): the truth is the only minimum, and the other
    branch's start, about a metre away, fits within the chi-square bound at 1.5 px."""
    tilted = vlcpose.Luminaire.rectangle(0.4, 0.2, (2.5, 2.5, 3.0), 30.0, (0.0, 1.0, 0.0))
    recording = record("walking", 1.0, 30.0, 2, sigma_px=0.0, luminaire=tilted)
    return recording.pixels[0], recording.camera, tilted, recording.poses[0]


def test_merged_wells_make_a_noise_free_scene_ambiguous_with_both_poses():
    pixels, camera, luminaire, truth = _merged_scene()
    result = vlcpose.solve(pixels, camera, luminaire, sigma_px=1.5)
    assert result.status == "ambiguous" and not result.ok
    # The pose is the noise-free minimum, exact; the alternative the other end of the valley.
    assert np.linalg.norm(result.pose.position - truth.position) < EXACT
    assert np.linalg.norm(result.alternative.position - truth.position) > 0.5
    # No minimum of its own: refined from the alternative, the solver descends to the truth.
    starts = (result.alternative.rotation[None, None].copy(), result.alternative.position[None, None].copy())
    _, position, *_ = ml.maximum_likelihood(starts, pixels[None], camera, luminaire.vertices_world, 1.5, 1e-6)
    assert np.linalg.norm(position[0] - truth.position) < EXACT
    # Both wells' figures: the second's covariance is the solver's formula at it, its fit within
    # the chi-square bound, and a merged valley's ends weigh the same.
    np.testing.assert_allclose(
        result.alternative_covariance, vlcpose.crlb(camera, luminaire, result.alternative, 1.5), rtol=1e-9
    )
    limit = verdict.chi_square_quantile(1e-6, 2) * 1.5**2
    assert 0 < 4 * result.alternative_reprojection_rms**2 <= limit
    assert result.alternative_likelihood == 1.0
    # The batch gives the single call's figures.
    batch = vlcpose.solve(np.stack([pixels, pixels]), camera, luminaire, sigma_px=1.5)
    assert batch.status.tolist() == ["ambiguous"] * 2
    np.testing.assert_allclose(batch.alternative_covariance[1], result.alternative_covariance, rtol=1e-9)
    np.testing.assert_allclose(batch.alternative.position[1], result.alternative.position, atol=1e-12)


def test_merged_wells_are_told_apart_by_the_chi_square_bound():
    # At 0.5 px the other end of the valley fits worse than the bound allows: the data exclude
    # it, and the scene is ok with no alternative.
    pixels, camera, luminaire, truth = _merged_scene()
    result = vlcpose.solve(pixels, camera, luminaire, sigma_px=0.5)
    assert result.status == "ok"
    assert np.isnan(result.alternative.position).all() and np.isnan(result.alternative_covariance).all()
    assert math.isnan(result.alternative_likelihood)
