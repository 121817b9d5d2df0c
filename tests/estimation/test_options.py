"""`SolveOptions` and `RefineOptions` (vlcpose/estimation/options.py, solvers/optim/options.py): the
same results as the keywords, conflicts and bad values refused by name, and every refinement
tunable reaching both compiled paths (one scene and a batch)."""

import dataclasses
import inspect

import numpy as np
import pytest

import vlcpose
from vlcpose.estimation.options import METHOD_OPTIONS
from vlcpose.sim import observe, random_scenes, table2_luminaire
from vlcpose.solvers.optim import refinement, verdict


@pytest.fixture(scope="module")
def noisy():
    scenes = random_scenes(64, luminaire=table2_luminaire(0.2, 20.0), seed=71)
    return scenes, observe(scenes.pixels, 2.0, 1, seed=72)


def _same(a, b):
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.pose.rotation, b.pose.rotation)
    np.testing.assert_array_equal(a.pose.position, b.pose.position)
    if a.covariance is not None:
        np.testing.assert_array_equal(a.covariance, b.covariance)


def test_method_options_are_the_solvers_keywords():
    for name, solver in vlcpose.SOLVERS.items():
        keywords = [p.name for p in inspect.signature(solver).parameters.values() if p.kind is p.KEYWORD_ONLY]
        assert tuple(keywords) == METHOD_OPTIONS[name], name


def test_defaults_are_todays_numbers():
    refine = vlcpose.RefineOptions()
    assert (refine.max_iterations, refine.attempts, refine.screen) == (
        refinement.MAX_ITERATIONS,
        refinement.ATTEMPTS,
        refinement.SCREEN,
    )
    assert refine.implausible == verdict.IMPLAUSIBLE and refine.test_probability == 1e-6
    # The tuple the kernels take by default is the defaults' own, field by field.
    assert refine.kernel() == refinement.DEFAULT_TUNING
    assert vlcpose.RefineOptions(max_iterations=7).kernel()[refinement.AT_ITERATIONS] == 7.0
    assert vlcpose.SolveOptions().given() == {}


def test_options_give_the_keywords_results(noisy):
    scenes, pixels = noisy
    height = scenes.poses.position[:, 2]
    down = -scenes.poses.rotation[:, 2, :]
    keywords = dict(sigma_px=2.0, gravity=down, gravity_sigma=0.02, bounds=((-9, -9, -9), (9, 9, 9)))
    options = vlcpose.SolveOptions(**keywords)
    _same(
        vlcpose.solve(pixels, scenes.camera, scenes.luminaire, **keywords),
        vlcpose.solve(pixels, scenes.camera, scenes.luminaire, options=options),
    )
    for method in ("ml", "vp4l"):
        one = vlcpose.solve(pixels[0], scenes.camera, scenes.luminaire, method, camera_height=height[0])
        other = vlcpose.SolveOptions(camera_height=height[0])
        _same(one, vlcpose.solve(pixels[0], scenes.camera, scenes.luminaire, method, options=other))
    world = scenes.luminaire.vertices_world
    _same(
        vlcpose.solve_points(pixels, scenes.camera, world, sigma_px=2.0, max_reprojection=0.2),
        vlcpose.solve_points(
            pixels, scenes.camera, world, options=vlcpose.SolveOptions(sigma_px=2.0, max_reprojection=0.2)
        ),
    )


def test_an_option_given_twice_names_both(noisy):
    scenes, pixels = noisy
    options = vlcpose.SolveOptions(sigma_px=0.5, max_reprojection=0.2)
    with pytest.raises(vlcpose.OptionError, match=r"sigma_px= and options\.sigma_px"):
        vlcpose.solve(pixels, scenes.camera, scenes.luminaire, sigma_px=0.7, options=options)
    with pytest.raises(vlcpose.OptionError, match=r"max_reprojection= and options\.max_reprojection"):
        vlcpose.solve(pixels, scenes.camera, scenes.luminaire, max_reprojection=0.3, options=options)
    with pytest.raises(vlcpose.OptionError, match=r"sigma_px= and options\.sigma_px"):
        vlcpose.solve_points(pixels, scenes.camera, scenes.luminaire.vertices_world, sigma_px=0.7, options=options)


def test_an_option_the_method_does_not_take_is_refused(noisy):
    scenes, pixels = noisy
    with pytest.raises(vlcpose.OptionError, match="sigma_px"):
        vlcpose.solve(pixels, scenes.camera, scenes.luminaire, "vp4l", options=vlcpose.SolveOptions(sigma_px=2))
    with pytest.raises(vlcpose.OptionError, match="room_height"):
        vlcpose.solve_points(
            pixels, scenes.camera, scenes.luminaire.vertices_world, options=vlcpose.SolveOptions(room_height=3.0)
        )
    with pytest.raises(vlcpose.OptionError, match="unknown options"):
        vlcpose.solve(pixels, scenes.camera, scenes.luminaire, options=vlcpose.SolveOptions(), sigma=2)
    with pytest.raises(vlcpose.OptionError, match="options must be"):
        vlcpose.solve(pixels, scenes.camera, scenes.luminaire, options={"sigma_px": 2})


@pytest.mark.parametrize(
    "field, value",
    [
        ("sigma_px", 0.0),
        ("max_reprojection", -1.0),
        ("check_mirror", "yes"),
        ("room_height", np.inf),
        ("steps", (0.01, 0.1)),
        ("steps", "abc"),
        ("gravity_sigma", -0.1),
        ("refine", {"max_iterations": 3}),
    ],
)
def test_bad_solve_options_name_the_field(field, value):
    with pytest.raises(vlcpose.OptionError, match=f"SolveOptions.{field}"):
        vlcpose.SolveOptions(**{field: value})


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_iterations", 0),
        ("attempts", 2.5),
        ("attempts", True),
        ("damping_start", 0.0),
        ("converged", np.nan),
        ("screen_decrease", 1.0),
        ("test_probability", 1.5),
        ("screen", "16"),
    ],
)
def test_bad_refine_options_name_the_field(field, value):
    with pytest.raises(vlcpose.OptionError, match=f"RefineOptions.{field}"):
        vlcpose.RefineOptions(**{field: value})


# Each tunable at a value far enough from its default to change some of the 64 noisy scenes.
CHANGED = {
    "max_iterations": 2,
    "attempts": 1,
    "damping_start": 10.0,
    "damping_rejected": 1e3,
    "damping_floor": 1.0,
    "converged": 1e-2,
    "converged_implausible": 1e-12,
    "exact_cost": 1e6,
    "implausible": 1e-3,
    "screen": 1e-3,
    "screen_decrease": 1e-6,
    "test_probability": 0.5,
}
# Two tests whose change shows only on top of another: the loose location of implausible minima
# (every minimum implausible), and the screen's decrease test (most starts screened out).
BASE = {"converged_implausible": {"implausible": 1e-3}, "screen_decrease": {"screen": 1e-3}}


def test_every_refine_field_is_listed():
    assert set(CHANGED) == {f.name for f in dataclasses.fields(vlcpose.RefineOptions)}


@pytest.mark.parametrize("field", sorted(CHANGED))
def test_each_refine_option_reaches_the_batch_and_the_single_solver(noisy, field):
    scenes, pixels = noisy
    base = BASE.get(field, {})
    refine = vlcpose.RefineOptions(**base, **{field: CHANGED[field]})

    def solved(**keywords):
        return vlcpose.solve(pixels, scenes.camera, scenes.luminaire, sigma_px=2.0, check_mirror=False, **keywords)

    _same(solved(), solved(refine=vlcpose.RefineOptions()))
    default, changed = solved(refine=vlcpose.RefineOptions(**base)), solved(refine=refine)
    differs = (default.status != changed.status) | np.any(default.pose.position != changed.pose.position, axis=1)
    assert differs.any(), field
    # The single scene's path (`ml.solve_one`) takes them too: the first scene the batch changed.
    i = int(np.flatnonzero(differs)[0])
    one = vlcpose.solve(pixels[i], scenes.camera, scenes.luminaire, sigma_px=2.0, check_mirror=False, refine=refine)
    assert one.status == changed.status[i]
    np.testing.assert_allclose(one.pose.position, changed.pose.position[i], rtol=1e-9, atol=1e-9)


def test_refine_options_reach_solve_points(noisy):
    scenes, pixels = noisy
    world = scenes.luminaire.vertices_world
    default = vlcpose.solve_points(pixels, scenes.camera, world, sigma_px=2.0)
    short = vlcpose.solve_points(
        pixels,
        scenes.camera,
        world,
        options=vlcpose.SolveOptions(sigma_px=2.0, refine=vlcpose.RefineOptions(max_iterations=2)),
    )
    assert np.any(default.pose.position != short.pose.position)
