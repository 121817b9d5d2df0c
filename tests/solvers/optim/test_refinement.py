"""The maximum-likelihood refinement of a pose to K known points (solvers/refinement.py): its
Jacobian, its retraction, its basin test, and exactness on noise-free points for K = 3, 4, 5 and
more, with points not seen and with lens distortion."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import vlcpose
from vlcpose.model import rotation as rot
from vlcpose.sim import observe, random_scenes, table2_luminaire
from vlcpose.solvers.optim import basins, refinement, residuals
from vlcpose.solvers.optim.options import DEFAULT_KERNEL

from ...conftest import cameras, point_scene, scenes

EXACT = 1e-9
_NO_MINIMUM = ((math.nan,) * 9, (math.nan,) * 3, math.nan, (math.nan,) * 21)


def _scene_arrays(s, i):
    return (
        np.ascontiguousarray(s.poses.rotation[i]),
        np.ascontiguousarray(s.poses.position[i]),
        s.luminaire.vertices_world,
        np.ascontiguousarray(s.pixels[i]),
    )


@given(scenes(distorted=True, count=1))
def test_jacobian_matches_finite_differences(s):
    rotation, position, world, pixels = _scene_arrays(s, 0)
    c = s.camera
    jacobian, residual = np.empty((8, 6)), np.empty(8)
    residuals.evaluate(
        rotation,
        position,
        world,
        pixels,
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.coefficients,
        c.dist is not None,
        jacobian,
        residual,
    )
    numeric = np.empty((8, 6))
    h = 1e-6
    for k in range(6):
        results = []
        for sign in (1, -1):
            delta = np.zeros(6)
            delta[k] = sign * h
            r = rot.from_rotvec(delta[:3]) @ rotation
            out = np.empty(8)
            residuals.evaluate(
                r,
                position + delta[3:],
                world,
                pixels,
                c.fx,
                c.fy,
                c.cx,
                c.cy,
                c.coefficients,
                c.dist is not None,
                np.empty((8, 6)),
                out,
            )
            results.append(out)
        numeric[:, k] = (results[0] - results[1]) / (2 * h)
    scale = np.abs(jacobian).max()
    np.testing.assert_allclose(jacobian, numeric, atol=1e-6 * scale)


def test_distortion_jacobian_matches_finite_differences():
    from vlcpose.model.camera import distort, distort_jacobian

    d = np.array([-0.25, 0.08, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.001, 0.002, 0.0005])
    for x, y in ((0.1, -0.2), (0.35, 0.25), (-0.3, 0.05)):
        analytic = np.array(distort_jacobian(x, y, d)).reshape(2, 2)
        h = 1e-7
        dx = (np.array(distort(x + h, y, d)) - np.array(distort(x - h, y, d))) / (2 * h)
        dy = (np.array(distort(x, y + h, d)) - np.array(distort(x, y - h, d))) / (2 * h)
        np.testing.assert_allclose(analytic, np.column_stack((dx, dy)), atol=1e-7)


def test_the_step_retraction_is_a_rotation_that_agrees_with_the_exponential_to_second_order():
    rng = np.random.default_rng(52)
    start = rot.from_rotvec(rng.normal(size=3))
    for size in (1e-1, 1e-2, 1e-3):
        omega = size * rng.normal(size=3)
        out = np.empty((3, 3))
        residuals.rotate_left(*omega, start, out)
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
        cost, _ = residuals.evaluate(
            rotation,
            position,
            lum.vertices_world,
            pixels[i],
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.coefficients,
            False,
            jacobian,
            residual,
        )
        hessian = jacobian.T @ jacobian
        # A pose 2 standard deviations away along a random direction of the covariance.
        rng = np.random.default_rng(i)
        offset = np.linalg.cholesky(result.covariance[i]) @ rng.normal(size=6)
        offset *= 2.0 / np.linalg.norm(np.linalg.solve(np.linalg.cholesky(result.covariance[i]), offset))
        near_rotation = rot.from_rotvec(offset[:3]) @ rotation
        near_position = position + offset[3:]
        near_cost, _ = residuals.evaluate(
            near_rotation,
            near_position,
            lum.vertices_world,
            pixels[i],
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.coefficients,
            False,
            jacobian,
            residual,
        )
        minimum = (tuple(rotation.ravel()), tuple(position), cost, tuple(hessian[np.triu_indices(6)]))
        explained_near += basins.in_basin(
            near_cost, tuple(near_rotation.ravel()), tuple(near_position), *minimum, centre
        )
        # The mirror pose behind the camera reprojects identically but is far away: never explained.
        half_turn = 2 * np.outer(lum.order_normal, lum.order_normal) - np.eye(3)
        mirror_rotation = half_turn @ rotation
        mirror_position = lum.center + half_turn @ (lum.center - position)
        explained_mirror += basins.in_basin(
            cost, tuple(mirror_rotation.ravel()), tuple(mirror_position), *minimum, centre
        )
    assert explained_near == result.ok.sum() and explained_mirror == 0


def _refined(rotation, position, world, pixels, camera, rng):
    """`refinement.refine` from the pose moved by about 0.03 rad and 3 % of the distance to the
    points seen, a tenth of that for three points, whose other exact fits (P3P's up to four
    poses) can lie a few per cent away: (rotation, position, sum of squares)."""
    centre = world[~np.isnan(pixels).any(axis=1)].mean(axis=0)
    distance = np.linalg.norm(centre - position)
    offset = 0.003 if np.count_nonzero(~np.isnan(pixels).any(axis=1)) == 3 else 0.03
    start_rotation = np.ascontiguousarray(rot.from_rotvec(offset * rng.normal(size=3) / np.sqrt(3)) @ rotation)
    start_position = position + offset * distance * rng.normal(size=3) / np.sqrt(3)
    c = camera
    work = refinement.workspace(2 * len(world) + residuals.PRIOR_ROWS)
    cost, _ = refinement.refine(
        start_rotation,
        start_position,
        world,
        np.ascontiguousarray(pixels),
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.coefficients,
        c.dist is not None,
        work,
        np.inf,
        np.inf,
        False,
        _NO_MINIMUM,
        tuple(centre),
        residuals.NO_PRIOR,
        DEFAULT_KERNEL,
    )
    return start_rotation, start_position, cost


def _assert_exact(rotation, position, truth_rotation, truth_position, cost, context):
    distance = max(1.0, np.linalg.norm(truth_position))
    assert 0.0 <= cost < 1e-16, context
    assert np.linalg.norm(position - truth_position) < EXACT * distance, context
    assert rot.angle_between(rotation, truth_rotation) < EXACT, context


def test_k_point_refinement_is_exact_on_noise_free_points_for_3_4_5_and_8_points():
    rng = np.random.default_rng(80)
    pinhole = vlcpose.Camera(800, 820, 320, 240, 640, 480)
    distorted = vlcpose.Camera(800, 790, 330, 235, 640, 480, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    for camera in (pinhole, distorted):
        for count in (3, 4, 5, 8):
            for coplanar in (False, True):
                for trial in range(5):
                    truth = point_scene(rng, camera, count, coplanar)
                    rotation, position, cost = _refined(*truth, camera, rng)
                    _assert_exact(
                        rotation,
                        position,
                        truth[0],
                        truth[1],
                        cost,
                        f"K {count}, coplanar {coplanar}, distorted {camera.dist is not None}, trial {trial}",
                    )


def test_points_not_seen_are_left_out_even_behind_the_camera():
    rng = np.random.default_rng(81)
    camera = vlcpose.Camera(800, 800, 320, 240, 640, 480, dist=(-0.1, 0.02, 0.0, 0.0, 0.0))
    for trial in range(10):
        rotation, position, world, pixels = point_scene(rng, camera, 7, coplanar=False)
        # Two rows not seen: one of them a point behind the camera, which cheirality would refuse.
        world[2] = position - 2.0 * rotation[:, 2]
        pixels[[2, 5]] = np.nan
        refined_rotation, refined_position, cost = _refined(rotation, position, world, pixels, camera, rng)
        _assert_exact(refined_rotation, refined_position, rotation, position, cost, f"trial {trial}")


def test_a_step_behind_the_camera_is_refused_and_a_start_behind_it_is_no_start():
    rng = np.random.default_rng(82)
    camera = vlcpose.Camera(800, 800, 320, 240, 640, 480)
    rotation, position, world, pixels = point_scene(rng, camera, 5, coplanar=False)
    # A start that puts every point behind the camera: the camera turned half round.
    behind = np.ascontiguousarray(rotation @ rot.from_rotvec([0.0, np.pi, 0.0]))
    cost, upper = refinement.refine(
        behind,
        position.copy(),
        world,
        pixels,
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        camera.coefficients,
        False,
        refinement.workspace(12),
        np.inf,
        np.inf,
        False,
        _NO_MINIMUM,
        tuple(world.mean(axis=0)),
        residuals.NO_PRIOR,
        DEFAULT_KERNEL,
    )
    assert cost == np.inf and not any(upper)


@given(
    cameras(distorted=True),
    st.integers(3, 9),
    st.booleans(),
    st.integers(0, 2**31 - 1),
    st.lists(st.integers(0, 8), max_size=3),
)
def test_refinement_is_exact_for_any_points_and_rows_not_seen_change_nothing(camera, count, coplanar, seed, unseen):
    # Property: from near the truth, the refinement reaches it exactly, for any K >= 3 points,
    # coplanar or not, and NaN rows added to them (points not seen) leave its result as it was
    # to rounding.
    rng = np.random.default_rng(seed)
    rotation, position, world, pixels = point_scene(rng, camera, count, coplanar)
    start = np.random.default_rng(seed + 1)
    refined_rotation, refined_position, cost = _refined(rotation, position, world, pixels, camera, start)
    _assert_exact(refined_rotation, refined_position, rotation, position, cost, f"seed {seed}")
    rows = sorted(set(u % (count + 1) for u in unseen))
    padded_world = np.insert(world, rows, rng.normal(size=(len(rows), 3)), axis=0)
    padded_pixels = np.insert(pixels, rows, np.nan, axis=0)
    again_rotation, again_position, again_cost = _refined(
        rotation, position, padded_world, padded_pixels, camera, np.random.default_rng(seed + 1)
    )
    # The same start: the same draws of the start's offset, whatever the point count.
    np.testing.assert_allclose(again_position, refined_position, rtol=0, atol=1e-12 * np.linalg.norm(position) + 1e-12)
    np.testing.assert_allclose(again_rotation, refined_rotation, rtol=0, atol=1e-12)
