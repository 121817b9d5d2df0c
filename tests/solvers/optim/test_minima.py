"""A scene's record of minima (solvers/minima.py): a start screened out could not have mattered."""

import numpy as np

from vlcpose.sim import observe, random_scenes, table2_luminaire
from vlcpose.solvers import TEST_PROBABILITY
from vlcpose.solvers.optim import luminaire_model, luminaire_starts, minima, ml, refinement, residuals, starts, verdict
from vlcpose.solvers.optim.options import DEFAULT_KERNEL


def _scene_record(pixels, camera, luminaire):
    """The one-slot scene record of one scene, pixels (4, 2), with no minimum, and the block
    holding its four starts, as `ml.solve_one` makes them."""
    fx, fy, cx, cy, d, distorted = ml.unpack_camera(camera.parameters)
    geometry = luminaire_model.luminaire_geometry(luminaire.parameters)
    scene, block = np.empty(minima.SCENE_FIELDS), luminaire_starts.empty_block()
    assert luminaire_starts.scene_starts(
        pixels[np.newaxis], np.nan, verdict.NO_PRIORS, geometry, fx, fy, cx, cy, d, distorted, block, scene
    )
    return scene, block


def _refine_from(q, t, pixels, camera, luminaire, scene, limit, screen):
    """`refinement.refine` from the pose (9-tuple, 3-tuple) with the scene record given, as
    `ml.refine_scene` calls it: its sum of squares (or its codes), normal matrix and the pose it
    reached."""
    c = camera
    rotation, position = np.array(q).reshape(3, 3), np.array(t)
    known, minimum = minima.first_minimum(scene, 0, 1)
    cost, upper = refinement.refine(
        rotation,
        position,
        luminaire.vertices_world,
        pixels,
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.coefficients,
        False,
        refinement.workspace(10),
        verdict.IMPLAUSIBLE * limit,
        screen,
        known,
        minimum,
        tuple(luminaire.center),
        residuals.NO_PRIOR,
        DEFAULT_KERNEL,
    )
    return cost, upper, (rotation, position)


def test_a_screened_start_leads_only_to_a_minimum_that_could_not_matter():
    lum = table2_luminaire(0.4, 20.0)
    sigma = 0.45
    s = random_scenes(200, luminaire=lum, seed=58)
    pixels = observe(s.pixels, sigma, 1, seed=59)
    limit = verdict.chi_square_quantile(TEST_PROBABILITY, 2) * sigma * sigma
    centre = tuple(lum.center)
    c = s.camera
    screened = 0
    for i in range(len(pixels)):
        scene, block = _scene_record(pixels[i], c, lum)
        best, upper, (rotation, position) = _refine_from(
            tuple(s.poses.rotation[i].ravel()), tuple(s.poses.position[i]), pixels[i], c, lum, scene, limit, np.inf
        )
        assert 0.0 <= best < limit, f"seed 58, scene {i}"
        alone = scene.copy()
        minima.record(scene, 0, 1, best, tuple(rotation.ravel()), tuple(position), upper, centre)
        screen = minima.screen_cost(scene, 0, 1, limit, refinement.SCREEN)
        # A start is followed while its cost stays below the screen: the screen lies above every
        # cost that could still matter, the chi-square limit and the best minimum's.
        assert np.isfinite(screen) and screen > max(limit, best), f"seed 58, scene {i}"
        for k in range(starts.STARTS):
            q, t = starts.start_pose(block, 0, k)
            if _refine_from(q, t, pixels[i], c, lum, scene, limit, screen)[0] < np.inf:
                continue
            # Screened out, or a start behind the camera: followed alone, it must reach no minimum
            # but the best within the chi-square limit, and none below the best.
            reached, _, (reached_rotation, reached_position) = _refine_from(
                q, t, pixels[i], c, lum, alone, limit, np.inf
            )
            if reached < np.inf:
                screened += 1
                same = (
                    np.linalg.norm(reached_position - position) < 1e-6
                    and np.abs(reached_rotation - rotation).max() < 1e-6
                )
                assert reached > max(limit, best) or same, f"seed 58, scene {i}, start {k}"
    # Most scenes' other planar branch is screened out at these tilts: the test must bite.
    assert screened > 50
