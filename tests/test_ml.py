"""The maximum-likelihood solver (solvers/ml.py) and absolute orientation (solvers/absolute_orientation.py)."""

import numpy as np
import pytest
from hypothesis import given

import vlcpose
from vlcpose import rotation as rot
from vlcpose.sim import observe, random_scenes, table2_camera, table2_luminaire
from vlcpose.solvers import TEST_PROBABILITY, ml
from vlcpose.uncertainty import position_rms

from .conftest import position_error, rotation_error, scenes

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
        rotation, position, *_ = ml.maximum_likelihood(starts, s.pixels, s.camera, s.luminaire.vertices_world, 1.0, 1e-6)
        ok = np.isfinite(position).all(axis=1)
        assert np.linalg.norm(position - s.poses.position, axis=1)[ok].max(initial=0) < EXACT, f"seed {s.seed}"


def _scene_arrays(s, i):
    return (np.ascontiguousarray(s.poses.rotation[i]), np.ascontiguousarray(s.poses.position[i]),
            s.luminaire.vertices_world, np.ascontiguousarray(s.pixels[i]))


@given(scenes(distorted=True, count=1))
def test_jacobian_matches_finite_differences(s):
    rotation, position, world, pixels = _scene_arrays(s, 0)
    c = s.camera
    jacobian, residual = np.empty((8, 6)), np.empty(8)
    ml.evaluate(rotation, position, world, pixels, c.fx, c.fy, c.cx, c.cy, c.coefficients, c.dist is not None,
                jacobian, residual)
    numeric = np.empty((8, 6))
    h = 1e-6
    for k in range(6):
        results = []
        for sign in (1, -1):
            delta = np.zeros(6)
            delta[k] = sign * h
            r = rot.from_rotvec(delta[:3]) @ rotation
            out = np.empty(8)
            ml.evaluate(r, position + delta[3:], world, pixels, c.fx, c.fy, c.cx, c.cy, c.coefficients,
                        c.dist is not None, np.empty((8, 6)), out)
            results.append(out)
        numeric[:, k] = (results[0] - results[1]) / (2 * h)
    scale = np.abs(jacobian).max()
    np.testing.assert_allclose(jacobian, numeric, atol=1e-6 * scale)


def test_distortion_jacobian_matches_finite_differences():
    from vlcpose.camera import distort, distort_jacobian

    d = np.array([-0.25, 0.08, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.001, 0.002, 0.0005])
    for x, y in ((0.1, -0.2), (0.35, 0.25), (-0.3, 0.05)):
        analytic = np.array(distort_jacobian(x, y, d)).reshape(2, 2)
        h = 1e-7
        dx = (np.array(distort(x + h, y, d)) - np.array(distort(x - h, y, d))) / (2 * h)
        dy = (np.array(distort(x, y + h, d)) - np.array(distort(x, y - h, d))) / (2 * h)
        np.testing.assert_allclose(analytic, np.column_stack((dx, dy)), atol=1e-7)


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
    _, position, _, _, _, codes = ml.maximum_likelihood(starts, s.pixels, s.camera, s.luminaire.vertices_world, 1.0, 1e-6)
    assert np.all(codes == vlcpose.status.DEGENERATE) and np.isnan(position).all()
    # Among the real starts the solution in front wins.
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire)
    assert result.ok.all() and position_error(result, s).max() < EXACT


def test_refinement_from_several_starts_keeps_the_one_in_front_and_counts_its_starts():
    s = random_scenes(20, seed=32)
    mirror_rotation, mirror_position = _mirror_pose(s)
    # The mirror first, then the truth: fewer starts than ml.STARTS, the unused ones never refined.
    starts = (np.stack([mirror_rotation, s.poses.rotation], axis=1),
              np.stack([mirror_position, s.poses.position], axis=1))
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


def test_cost_only_evaluation_matches_the_full_one():
    s = random_scenes(20, seed=41)
    pixels = observe(s.pixels, 1.0, 1, seed=42)
    full_jacobian, full_residual = np.empty((8, 6)), np.empty(8)
    for i in range(20):
        args = (s.poses.rotation[i], s.poses.position[i], s.luminaire.vertices_world, pixels[i], s.camera.fx,
                s.camera.fy, s.camera.cx, s.camera.cy, s.camera.coefficients, False)
        cost, front = ml.evaluate(*args, full_jacobian, full_residual)
        cost_only, front_only = ml.pose_cost(tuple(s.poses.rotation[i].ravel()), tuple(s.poses.position[i]),
                                             tuple(s.luminaire.vertices_world.ravel()), tuple(pixels[i].ravel()),
                                             *args[4:])
        # Two compiled functions: the same sum to rounding (LLVM may contract it differently).
        assert cost_only == pytest.approx(cost, rel=1e-12) and front_only == front
        assert cost == pytest.approx(np.sum(full_residual ** 2), rel=1e-12)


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


def test_ldlt_inverse_matches_numpy_and_refuses_a_singular_matrix():
    rng = np.random.default_rng(51)
    for _ in range(20):
        a = rng.normal(size=(8, 6))
        matrix = a.T @ a
        out = np.empty((6, 6))
        assert ml.inverse_normal(matrix, 2.5, out)
        np.testing.assert_allclose(out, 2.5 * np.linalg.inv(matrix), rtol=1e-9, atol=1e-12)
    rank_deficient = np.outer(np.arange(6.0), np.arange(6.0))
    refused = np.zeros((6, 6))
    assert not ml.inverse_normal(rank_deficient, 1.0, refused) and np.isnan(refused).all()


def test_the_step_retraction_is_a_rotation_that_agrees_with_the_exponential_to_second_order():
    rng = np.random.default_rng(52)
    start = rot.from_rotvec(rng.normal(size=3))
    for size in (1e-1, 1e-2, 1e-3):
        omega = size * rng.normal(size=3)
        out = np.empty((3, 3))
        ml.rotate_left(*omega, start, out)
        np.testing.assert_allclose(out @ out.T, np.eye(3), atol=1e-14)
        exact = rot.from_rotvec(omega) @ start
        # The difference is third order in |omega|.
        assert np.abs(out - exact).max() < 0.1 * np.linalg.norm(omega) ** 3 + 1e-15


def test_a_start_in_a_minimums_basin_is_explained_and_the_other_branch_is_not():
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(50, luminaire=lum, seed=53)
    pixels = observe(s.pixels, 0.45, 1, seed=54)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=0.45)
    c = s.camera
    centre = tuple(lum.center)
    explained_near = explained_mirror = 0
    for i in np.flatnonzero(result.ok):
        rotation, position = result.pose.rotation[i].copy(), result.pose.position[i].copy()
        jacobian, residual = np.empty((8, 6)), np.empty(8)
        cost, _ = ml.evaluate(rotation, position, lum.vertices_world, pixels[i], c.fx, c.fy, c.cx, c.cy,
                              c.coefficients, False, jacobian, residual)
        hessian = jacobian.T @ jacobian
        # A pose 2 standard deviations away along a random direction of the covariance.
        rng = np.random.default_rng(i)
        offset = np.linalg.cholesky(result.covariance[i]) @ rng.normal(size=6)
        offset *= 2.0 / np.linalg.norm(np.linalg.solve(np.linalg.cholesky(result.covariance[i]), offset))
        near_rotation = rot.from_rotvec(offset[:3]) @ rotation
        near_position = position + offset[3:]
        near_cost, _ = ml.evaluate(near_rotation, near_position, lum.vertices_world, pixels[i], c.fx, c.fy, c.cx,
                                   c.cy, c.coefficients, False, jacobian, residual)
        minimum = (tuple(rotation.ravel()), tuple(position), cost, tuple(hessian[np.triu_indices(6)]))
        explained_near += ml.in_basin(near_cost, tuple(near_rotation.ravel()), tuple(near_position), *minimum, centre)
        # The mirror pose behind the camera reprojects identically but is far away: never explained.
        half_turn = 2 * np.outer(lum.order_normal, lum.order_normal) - np.eye(3)
        mirror_rotation = half_turn @ rotation
        mirror_position = lum.center + half_turn @ (lum.center - position)
        explained_mirror += ml.in_basin(cost, tuple(mirror_rotation.ravel()), tuple(mirror_position), *minimum, centre)
    assert explained_near == result.ok.sum() and explained_mirror == 0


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
    assert np.all(relative[uncertain] > ml.MAX_RELATIVE_DEVIATION)
    assert np.all(relative[result.ok] <= ml.MAX_RELATIVE_DEVIATION)
    # Gross failure as the issue defines it: beyond 5 times the scene's bound and beyond 5 cm.
    bound = position_rms(vlcpose.crlb(s.camera, lum, s.poses, sigma))
    error = position_error(result, s)
    assert not np.any(result.ok & (error > 5 * bound) & (error > 0.05)), "seed 55"
    # At the Table II noise nothing is that uncertain.
    quiet = vlcpose.solve(observe(s.pixels, 0.45, 1, seed=57), s.camera, lum, sigma_px=0.45)
    assert not np.any(quiet.status == "uncertain")


def _scene_record(pixels, camera, luminaire):
    """The one-slot scene record of one scene, pixels (4, 2), with no minimum, and the block
    holding its four starts, as `ml.solve_one` makes them."""
    fx, fy, cx, cy, d, distorted = ml.unpack_camera(camera.parameters)
    vertices_world, geometry = ml.unpack_luminaire(luminaire.parameters)
    scene, block = np.empty(ml.SCENE_FIELDS), ml.empty_block()
    assert ml.scene_starts(pixels[np.newaxis], np.nan, geometry, vertices_world, fx, fy, cx, cy, d, distorted, block,
                           scene)
    return scene, block


def _refine_from(q, t, pixels, camera, luminaire, scene, limit, screen):
    """`ml.refine` from the pose (9-tuple, 3-tuple) with the scene record given: its sum of
    squares (or its codes), normal matrix and the pose it reached."""
    c = camera
    rotation, position = np.array(q).reshape(3, 3), np.array(t)
    cost, upper = ml.refine(rotation, position, luminaire.vertices_world, pixels, c.fx, c.fy, c.cx, c.cy,
                            c.coefficients, False, ml.workspace(), scene, ml.IMPLAUSIBLE * limit, screen,
                            tuple(luminaire.center))
    return cost, upper, (rotation, position)


def test_a_screened_start_leads_only_to_a_minimum_that_could_not_matter():
    lum = table2_luminaire(0.4, 20.0)
    sigma = 0.45
    s = random_scenes(200, luminaire=lum, seed=58)
    pixels = observe(s.pixels, sigma, 1, seed=59)
    limit = ml.chi_square_2dof(TEST_PROBABILITY) * sigma * sigma
    centre = tuple(lum.center)
    c = s.camera
    screened = 0
    for i in range(len(pixels)):
        scene, block = _scene_record(pixels[i], c, lum)
        best, upper, (rotation, position) = _refine_from(tuple(s.poses.rotation[i].ravel()),
                                                         tuple(s.poses.position[i]), pixels[i], c, lum, scene,
                                                         limit, np.inf)
        assert 0.0 <= best < limit, f"seed 58, scene {i}"
        alone = scene.copy()
        ml.record(scene, 0, 1, best, tuple(rotation.ravel()), tuple(position), upper, centre)
        screen = ml.screen_cost(scene, 0, 1, limit)
        assert screen == ml.SCREEN * max(limit, best)
        for k in range(ml.STARTS):
            q, t = ml.start_pose(block, 0, k)
            if _refine_from(q, t, pixels[i], c, lum, scene, limit, screen)[0] < np.inf:
                continue
            # Screened out, or a start behind the camera: followed alone, it must reach no minimum
            # but the best within the chi-square limit, and none below the best.
            reached, _, (reached_rotation, reached_position) = _refine_from(q, t, pixels[i], c, lum, alone, limit,
                                                                            np.inf)
            if reached < np.inf:
                screened += 1
                same = (np.linalg.norm(reached_position - position) < 1e-6
                        and np.abs(reached_rotation - rotation).max() < 1e-6)
                assert reached > max(limit, best) or same, f"seed 58, scene {i}, start {k}"
    # Most scenes' other planar branch is screened out at these tilts: the test must bite.
    assert screened > 50


def test_a_refinement_past_a_saddle_is_followed_to_its_end_not_taken_for_a_second_minimum():
    # bench_accuracy's "tilt 20 Y, 20 cm, 0.45 px", scene 708 of seed 7000. The other planar
    # branch's refinement crawls to a saddle between the branches, leaves it, and reaches the
    # best minimum's basin after 31 iterations; cut at 30, it stopped inside the chi-square limit
    # and made the scene "ambiguous" with a pose that was no minimum.
    lum = table2_luminaire(0.2, 20.0)
    pixels = np.array([[489.16324812450114, 218.00036971826404], [435.9703033491927, 162.44904960288963],
                       [189.80250297043395, 390.7190424415972], [231.7126931403165, 432.5841011013894]])
    truth = np.array([0.535433427434473, 2.7098215955841214, 1.6588447984549646])
    result = vlcpose.solve(pixels, table2_camera(), lum, sigma_px=2 / np.sqrt(20))
    assert result.status == "ok"
    assert np.linalg.norm(result.pose.position - truth) < 0.05


def test_a_crawl_of_more_than_100_iterations_is_followed_to_its_end_too():
    # bench_accuracy's "tilt 20 Y, 40 cm, 4.0 px", scene 3458 of seed 12000: a refinement needs
    # more than 100 iterations past the saddle; cut at 100, its last pose lay inside the
    # chi-square limit, 2.8 m from the best minimum, and the scene was called "ambiguous".
    lum = table2_luminaire(0.4, 20.0)
    pixels = np.array([[228.72451797415854, 172.46603699582934], [183.44780571209537, 231.13839679826023],
                       [362.42499347437047, 371.0481128264334], [396.9961118758789, 309.62892660158275]])
    single = vlcpose.solve(pixels, table2_camera(), lum, sigma_px=4.0)
    batch = vlcpose.solve(np.stack([pixels] * 3), table2_camera(), lum, sigma_px=4.0)
    assert single.status == "uncertain"
    assert np.isnan(single.alternative.position).all()
    assert list(batch.status) == ["uncertain"] * 3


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
