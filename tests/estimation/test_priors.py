"""The gravity prior and the bounds of "ml" and `solve_points` (vlcpose/estimation/priors.py,
solvers/refinement.py's prior rows, solvers/minima.py's bounds)."""

import numpy as np
import pytest
from hypothesis import given

import vlcpose
from vlcpose.estimation.bounds import position_rms
from vlcpose.estimation.priors import gravity_priors
from vlcpose.model import rotation as rot
from vlcpose.sim import gravity_readings, observe, random_scenes, table2_camera, table2_luminaire
from vlcpose.solvers.optim import ml

from ..conftest import position_error, rotation_error, scenes

EXACT = 1e-9
ONE_DEGREE = np.radians(1.0)


def _down(poses):
    """The true camera-frame direction of gravity of each pose, R^T (0, 0, -1)."""
    return gravity_readings(poses, 0.0)


@given(scenes(distorted=True))
def test_a_perfect_gravity_changes_nothing_on_noise_free_scenes(s):
    plain = vlcpose.solve(s.pixels, s.camera, s.luminaire)
    prior = vlcpose.solve(s.pixels, s.camera, s.luminaire, gravity=_down(s.poses), gravity_sigma=ONE_DEGREE)
    assert position_error(prior, s).max() < EXACT, f"seed {s.seed}"
    assert rotation_error(prior, s).max() < EXACT, f"seed {s.seed}"
    assert np.abs(prior.pose.position - plain.pose.position).max() < EXACT, f"seed {s.seed}"
    assert (prior.status == plain.status).all() or set(prior.status) <= {"ok"}, f"seed {s.seed}"
    assert prior.reprojection_rms.max() < 1e-6
    one = vlcpose.solve(s.pixels[0], s.camera, s.luminaire, gravity=_down(s.poses)[0], gravity_sigma=ONE_DEGREE)
    assert np.abs(one.pose.position - s.poses.position[0]).max() < EXACT, f"seed {s.seed}"
    points = vlcpose.solve_points(
        s.pixels, s.camera, s.luminaire.vertices_world, gravity=_down(s.poses), gravity_sigma=ONE_DEGREE
    )
    assert np.abs(points.pose.position - s.poses.position).max() < EXACT, f"seed {s.seed}"


@given(scenes(tilted=True))
def test_the_prior_only_adds_information_and_the_covariance_is_its_bound(s):
    # Fisher information adds: the bound with the prior is below the bound without, in the
    # order of positive semi-definite matrices; at the exact pose, "ml"'s covariance is it.
    without = vlcpose.crlb(s.camera, s.luminaire, s.poses, 1.0)
    bound = vlcpose.crlb(s.camera, s.luminaire, s.poses, 1.0, gravity_sigma=ONE_DEGREE)
    for a, b in zip(without, bound):
        gap = np.linalg.eigvalsh(a - b)
        assert gap.min() >= -1e-9 * np.abs(a).max(), f"seed {s.seed}"
    # Rotation about the vertical is all the prior cannot see: its information on it is nil.
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire, gravity=_down(s.poses), gravity_sigma=ONE_DEGREE)
    for i in range(len(s)):
        scale = np.abs(bound[i]).max()
        np.testing.assert_allclose(result.covariance[i], bound[i], rtol=0, atol=1e-6 * scale, err_msg=f"seed {s.seed}")


def test_the_prior_reaches_its_bound_and_its_covariance_is_honest():
    # The hardest condition of bench_accuracy (20 cm, tilted 40 degrees, 4 px) with a 1-degree
    # gravity: every scene's pose, ok or not, against the bound with the prior.
    seed = 271
    print(f"seed {seed}")
    lum = table2_luminaire(0.2, 40.0)
    s = random_scenes(2400, luminaire=lum, seed=seed)
    sigma = 4.0
    pixels = observe(s.pixels, sigma, 1, seed=seed + 1)
    gravity = gravity_readings(s.poses, ONE_DEGREE, seed=seed + 2)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=sigma, gravity=gravity, gravity_sigma=ONE_DEGREE)
    bound = vlcpose.crlb(s.camera, lum, s.poses, sigma, gravity_sigma=ONE_DEGREE)
    error = np.linalg.norm(result.pose.position - s.poses.position, axis=1)
    ratio = np.sqrt(np.mean(error**2) / np.mean(position_rms(bound) ** 2))
    # Seed 271: 0.987 of the bound (seeds 271-290: 0.978-1.044); the band 0.93-1.09 holds them
    # with 4 % to spare and fails a 10 % change either way.
    assert 0.93 < ratio < 1.09, f"position RMS {ratio:.3f} x the bound, seed {seed}"
    # Seed 271: one pose of 2400 not ok (seeds 271-290: at most one).
    assert np.mean(~result.ok) < 0.002, f"seed {seed}"
    # Normalised estimation error squared over the ok poses: 6 on average for an honest
    # covariance (the first-order one, at the estimate).
    ok = result.ok
    omega = rot.to_rotvec(result.pose.rotation[ok] @ np.swapaxes(s.poses.rotation[ok], -1, -2))
    e = np.concatenate((omega, result.pose.position[ok] - s.poses.position[ok]), axis=1)
    nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(result.covariance[ok]), e)
    # Seed 271: 6.29 (seeds 271-290: 6.29-6.83; the first-order covariance is a little small
    # at 4 px): 6.1-7.0 fails a covariance 10 % off either way.
    assert 6.1 < nees.mean() < 7.0, f"NEES {nees.mean():.2f}, seed {seed}"


def test_gravity_picks_the_true_pose_of_an_ambiguous_pair():
    seed = 36
    lum = vlcpose.Luminaire.rectangle(0.2, 0.2, (2.5, 2.5, 3.0))
    s = random_scenes(300, luminaire=lum, seed=seed, height_range=(0.0, 0.3))
    pixels = observe(s.pixels, 2.0, 1, seed=seed + 1)
    plain = vlcpose.solve(pixels, s.camera, lum, sigma_px=2.0)
    ambiguous = plain.status == "ambiguous"
    assert ambiguous.sum() >= 5, f"seed {seed}"
    gravity = gravity_readings(s.poses, ONE_DEGREE, seed=seed + 2)
    prior = vlcpose.solve(pixels, s.camera, lum, sigma_px=2.0, gravity=gravity, gravity_sigma=ONE_DEGREE)
    assert (prior.status[ambiguous] == "ok").all(), f"seed {seed}: {prior.status[ambiguous]}"
    # The one it picks is the true branch: of the pair, the pose whose rotation is nearer the
    # truth, where the two differ by more than 10 degrees (10 sigma of the gravity).
    truth = s.poses.rotation
    first = rot.angle_between(plain.pose.rotation, truth)
    second = rot.angle_between(plain.alternative.rotation, truth)
    nearer = np.where((first <= second)[:, None, None], plain.pose.rotation, plain.alternative.rotation)
    farther = np.where((first <= second)[:, None, None], plain.alternative.rotation, plain.pose.rotation)
    apart = ambiguous & (np.abs(first - second) > np.radians(10.0))
    picked = rot.angle_between(prior.pose.rotation, nearer) < rot.angle_between(prior.pose.rotation, farther)
    assert apart.sum() >= 5 and picked[apart].all(), f"seed {seed}: {np.flatnonzero(apart & ~picked)}"


def test_a_gravity_the_image_contradicts_is_inconsistent():
    s = random_scenes(50, luminaire=table2_luminaire(0.4, 20.0), seed=40)
    pixels = observe(s.pixels, 0.45, 1, seed=41)
    # Gravity turned by 10 degrees (10 sigma) from the truth, across it.
    down = _down(s.poses)
    across = np.cross(down, (1.0, 0.0, 0.0))
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    wrong = np.cos(np.radians(10.0)) * down + np.sin(np.radians(10.0)) * across
    result = vlcpose.solve(pixels, s.camera, s.luminaire, sigma_px=0.45, gravity=wrong, gravity_sigma=ONE_DEGREE)
    assert (result.status == "inconsistent").all()
    one = vlcpose.solve(pixels[0], s.camera, s.luminaire, sigma_px=0.45, gravity=wrong[0], gravity_sigma=ONE_DEGREE)
    assert one.status == "inconsistent"
    # The reprojection RMS is the pixels' alone, the prior's share taken out.
    right = vlcpose.solve(
        pixels, s.camera, s.luminaire, sigma_px=0.45, gravity=_down(s.poses), gravity_sigma=ONE_DEGREE
    )
    assert np.all(right.reprojection_rms < 2.0)


def test_single_calls_with_a_prior_and_bounds_give_the_batch_rows():
    lum = vlcpose.Luminaire.rectangle(0.2, 0.2, (2.5, 2.5, 3.0))
    s = random_scenes(40, luminaire=lum, seed=42, height_range=(0.0, 0.3))
    pixels = observe(s.pixels, 1.0, 1, seed=43)
    gravity = gravity_readings(s.poses, ONE_DEGREE, seed=44)
    options = dict(sigma_px=1.0, gravity=gravity, gravity_sigma=ONE_DEGREE, bounds=((0, 0, 0), (5, 5, 3)))
    batch = vlcpose.solve(pixels, s.camera, lum, **options)
    points = vlcpose.solve_points(pixels, s.camera, lum.vertices_world, **options)
    for i in range(len(pixels)):
        one = vlcpose.solve(pixels[i], s.camera, lum, **dict(options, gravity=gravity[i]))
        assert one.status == batch.status[i], f"scene {i}"
        np.testing.assert_allclose(one.pose.position, batch.pose.position[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            one.covariance, batch.covariance[i], rtol=0, atol=1e-9 * np.abs(batch.covariance[i]).max()
        )
        assert one.reprojection_rms == pytest.approx(batch.reprojection_rms[i], rel=1e-9, abs=1e-12)
    # The point-set solver runs the same cost from other starts: the same minima.
    same = (points.status == batch.status) & batch.ok
    assert same.mean() > 0.8
    deviation = np.sqrt(np.diagonal(batch.covariance[same], axis1=1, axis2=2)[:, 3:])
    assert np.all(np.abs(points.pose.position[same] - batch.pose.position[same]) < 1e-3 * deviation)


def _ambiguous_scenes(seed=36):
    lum = vlcpose.Luminaire.rectangle(0.2, 0.2, (2.5, 2.5, 3.0))
    s = random_scenes(300, luminaire=lum, seed=seed, height_range=(0.0, 0.3))
    pixels = observe(s.pixels, 2.0, 1, seed=seed + 1)
    result = vlcpose.solve(pixels, s.camera, lum, sigma_px=2.0)
    keep = np.flatnonzero(result.status == "ambiguous")
    assert keep.size >= 2, f"seed {seed}"
    return s, pixels, result, keep


def _outside_by(position, box, deviation):
    """How many of its standard deviations `position` is outside `box`, on its worst axis."""
    low, high = np.asarray(box[0]), np.asarray(box[1])
    return np.max(np.maximum(low - position, position - high) / deviation)


def test_bounds_resolve_an_ambiguous_pair_to_the_pose_inside():
    s, pixels, result, keep = _ambiguous_scenes()
    print("seed 36")
    tried = 0
    for i in keep:
        first, second = result.pose.position[i], result.alternative.position[i]
        pair = vlcpose.Pose(
            np.stack((result.pose.rotation[i], result.alternative.rotation[i])), np.stack((first, second))
        )
        deviation = np.sqrt(np.diagonal(vlcpose.crlb(s.camera, s.luminaire, pair, 2.0)[:, 3:, 3:], axis1=1, axis2=2))
        # A box around each pose of the pair, its edges halfway to the other.
        for inside, outside, spread in ((first, second, deviation[1]), (second, first, deviation[0])):
            half = 0.5 * np.abs(inside - outside) + 1e-12
            box = (inside - half, inside + half)
            if _outside_by(outside, box, spread) <= 4.0:
                continue  # within the margin of its own uncertainty (minima.BOUNDS_SIGMAS): not excluded
            tried += 1
            one = vlcpose.solve(pixels[i], s.camera, s.luminaire, sigma_px=2.0, bounds=box)
            np.testing.assert_allclose(one.pose.position, inside, atol=1e-9, err_msg=f"scene {i}")
            # Ok when that pose passes the usual tests, as the uncertainty test may not.
            assert one.status in ("ok", "uncertain"), f"scene {i}: {one.status}"
            assert np.isnan(one.alternative.position).all()
        # A box holding neither: no pose wins.
        far = ((10.0, 10.0, 10.0), (11.0, 11.0, 11.0))
        out = vlcpose.solve(pixels[i], s.camera, s.luminaire, sigma_px=2.0, bounds=far)
        assert out.status == "out-of-bounds" and not out.ok
    assert tried >= 10
    # Bounds that hold every pose change nothing.
    room = vlcpose.solve(pixels, s.camera, s.luminaire, sigma_px=2.0, bounds=((-1e3,) * 3, (1e3,) * 3))
    assert (room.status == result.status).all()
    np.testing.assert_array_equal(room.pose.position, result.pose.position)


def test_a_minimum_above_the_ceiling_never_wins():
    # The hardest condition's scenes, whose ambiguous pairs can put a pose above the 3 m ceiling.
    seed = 7
    lum = table2_luminaire(0.2, 40.0)
    s = random_scenes(800, luminaire=lum, seed=seed)
    pixels = observe(s.pixels, 4.0, 1, seed=seed + 1)
    room = ((0.0, 0.0, 0.0), (5.0, 5.0, 3.0))
    plain = vlcpose.solve(pixels, s.camera, lum, sigma_px=4.0)
    bounded = vlcpose.solve(pixels, s.camera, lum, sigma_px=4.0, bounds=room)
    above = plain.pose.position[:, 2] > 3.0
    print(f"seed {seed}: {above.sum()} first poses above the ceiling")
    assert above.any()
    found = bounded.status != "out-of-bounds"
    margin = 3.0 * np.sqrt(bounded.covariance[:, 5, 5])
    assert np.all(bounded.pose.position[found, 2] <= 3.0 + margin[found])
    assert np.all(bounded.status[~found] == "out-of-bounds")
    # Where the pose above the ceiling by more than the margin was one of an ambiguous pair and
    # the other is inside, the other one is taken.
    beyond = plain.pose.position[:, 2] > 3.0 + 3.0 * np.sqrt(plain.covariance[:, 5, 5])
    other = plain.alternative.position
    other_inside = np.all((other >= room[0]) & (other <= room[1]), axis=1)
    resolved = beyond & (plain.status == "ambiguous") & other_inside
    print(f"{resolved.sum()} resolved")
    assert resolved.any()
    np.testing.assert_allclose(bounded.pose.position[resolved], plain.alternative.position[resolved], atol=1e-9)


@pytest.mark.parametrize(
    "options, match",
    [
        (dict(gravity=(0, 0, 1)), "gravity_sigma"),
        (dict(gravity_sigma=0.01), "gravity"),
        (dict(gravity=(0, 0, 9.81), gravity_sigma=0.01), "unit"),
        (dict(gravity=(0, 0, 0), gravity_sigma=0.01), "unit"),
        (dict(gravity=(np.nan, 0, 1), gravity_sigma=0.01), "finite"),
        (dict(gravity=(0, 1), gravity_sigma=0.01), "shape"),
        (dict(gravity=np.zeros((5, 3)) + (0, 0, 1), gravity_sigma=0.01), "shape"),
        (dict(gravity="down", gravity_sigma=0.01), "gravity"),
        (dict(gravity=(0, 0, 1), gravity_sigma=0.0), "gravity_sigma"),
        (dict(gravity=(0, 0, 1), gravity_sigma=2.0), "gravity_sigma"),
        (dict(gravity=(0, 0, 1), gravity_sigma=np.nan), "gravity_sigma"),
        (dict(bounds=(0, 0, 0)), "bounds"),
        (dict(bounds=((0, 0, 0), (5, 5))), "bounds"),
        (dict(bounds=((0, 0, np.nan), (5, 5, 3))), "bounds"),
        (dict(bounds=((0, 0, 3), (5, 5, 0))), "bounds"),
        (dict(bounds="room"), "bounds"),
    ],
)
def test_bad_priors_raise_naming_the_argument(options, match):
    s = random_scenes(2, seed=45)
    for call in (
        lambda: vlcpose.solve(s.pixels, s.camera, s.luminaire, **options),
        lambda: vlcpose.solve(s.pixels[0], s.camera, s.luminaire, **options),
        lambda: vlcpose.solve_points(s.pixels, s.camera, s.luminaire.vertices_world, **options),
    ):
        with pytest.raises(vlcpose.VlcposeError, match=match):
            call()
    with pytest.raises(vlcpose.errors.OptionError):
        vlcpose.solve(s.pixels, s.camera, s.luminaire, **dict(options, gravity=(0, 0, 9.81), gravity_sigma=0.01))


def test_the_paper_methods_refuse_a_prior_and_crlb_checks_its_sigma():
    s = random_scenes(2, seed=46)
    with pytest.raises(vlcpose.errors.OptionError, match="gravity"):
        vlcpose.solve(s.pixels, s.camera, s.luminaire, method="vp4l", gravity=(0, 0, 1), gravity_sigma=0.01)
    for bad in (0.0, -1.0, 5.0, "x"):
        with pytest.raises(vlcpose.VlcposeError, match="gravity_sigma"):
            vlcpose.crlb(s.camera, s.luminaire, s.poses, 1.0, gravity_sigma=bad)
    # A gravity nearly normalised is taken, renormalised.
    almost = _down(s.poses) * (1 + 5e-4)
    result = vlcpose.solve(s.pixels, s.camera, s.luminaire, gravity=almost, gravity_sigma=ONE_DEGREE)
    assert result.ok.all()


def test_the_oracle_takes_the_prior():
    s = random_scenes(20, luminaire=table2_luminaire(0.2, 40.0), seed=47, camera=table2_camera())
    pixels = observe(s.pixels, 4.0, 1, seed=48)
    gravity = gravity_readings(s.poses, ONE_DEGREE, seed=49)
    priors = gravity_priors(gravity, ONE_DEGREE, len(s), 4.0)
    starts = (s.poses.rotation[:, None].copy(), s.poses.position[:, None].copy())
    rotation, position, _, _, covariance, codes = ml.maximum_likelihood(
        starts, pixels, s.camera, s.luminaire.vertices_world, 4.0, 1e-6, priors
    )
    result = vlcpose.solve(pixels, s.camera, s.luminaire, sigma_px=4.0, gravity=gravity, gravity_sigma=ONE_DEGREE)
    same = result.ok & (codes == vlcpose.status.OK)
    assert same.mean() > 0.8
    # One minimum, each refinement stopped within its tolerance: far below the pose's deviation.
    deviation = np.sqrt(np.diagonal(result.covariance[same], axis1=1, axis2=2)[:, 3:])
    assert np.all(np.abs(position[same] - result.pose.position[same]) < 1e-3 * deviation)


def test_the_mirror_check_takes_each_scenes_gravity():
    # The re-solve of doubtful scenes in the reversed order passes on their rows of an (N, 3)
    # gravity.
    s = random_scenes(5, seed=50)
    reversed_order = s.pixels[:, [0, 3, 2, 1]]
    result = vlcpose.solve(reversed_order, s.camera, s.luminaire, gravity=_down(s.poses), gravity_sigma=ONE_DEGREE)
    assert (result.status == "mirrored").all()
    one = vlcpose.solve(reversed_order[0], s.camera, s.luminaire, gravity=_down(s.poses)[0], gravity_sigma=ONE_DEGREE)
    assert one.status == "mirrored"


@pytest.mark.parametrize(
    "options", [{"gravity": (0.0, 0.0, -1.0), "gravity_sigma": 0.02}, {"bounds": ((0, 0, 0), (5, 5, 3))}]
)
def test_per_point_sigmas_refuse_a_prior_rather_than_drop_it(options):
    # The weighted polish refines without a prior: a prior given with it is refused, never ignored.
    s = random_scenes(1, seed=3)
    with pytest.raises(vlcpose.errors.OptionError, match="sigma_px"):
        vlcpose.solve_points(s.pixels[0], s.camera, s.luminaire.vertices_world, sigma_px=np.full(4, 0.5), **options)
