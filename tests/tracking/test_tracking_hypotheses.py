"""The bank of hypotheses (vlcpose.tracking.bank): an ambiguous stretch reported as such, a wrong
branch the frames contradict dies within a bounded time, the right one survives a drop-out, a
track the frames contradict gives way, the covariance honest over a long static scene, and each
of the bank's settings has its effect."""

import numpy as np
import pytest

from vlcpose import Pose, PoseResult
from vlcpose.model import rotation as rot
from vlcpose.tracking import Tracker, nees, track

from .test_tracking import POSE_COVARIANCE, RATE, _walk, batch_result, frame_result

# The other branch of a planar ambiguity, as the solver gives it: turned 20 degrees, 80 cm away.
TURN, OFFSET = np.array([0.35, 0.0, 0.0]), np.array([0.0, 0.8, 0.0])


def _second(count: int) -> np.ndarray:
    """The second poses' own covariances (the first poses' here, as a caller with vlcpose.crlb
    gives them: without them the tracker takes a looser bound, which weighs the second pose down)."""
    return np.broadcast_to(POSE_COVARIANCE, (count, 6, 6))


def _results(times, rotations, positions, ambiguous, rng=None, wrong_first=True) -> PoseResult:
    """Each frame "ambiguous" (both poses, the wrong one first when `wrong_first`) where
    `ambiguous`, "ok" (the true pose) elsewhere; with `rng`, pose noise at POSE_COVARIANCE."""
    count = times.size
    if rng is not None:
        noise = rng.multivariate_normal(np.zeros(6), POSE_COVARIANCE, count)
        rotations = rot.from_rotvec(noise[:, :3]) @ rotations
        positions = positions + noise[:, 3:]
    wrong_rotations = rot.from_rotvec(np.broadcast_to(TURN, (count, 3))) @ rotations
    wrong_positions = positions + OFFSET
    swap = ambiguous & wrong_first
    first_r = np.where(swap[:, None, None], wrong_rotations, rotations)
    first_p = np.where(swap[:, None], wrong_positions, positions)
    second_r = np.where(swap[:, None, None], rotations, wrong_rotations)
    second_p = np.where(swap[:, None], positions, wrong_positions)
    second_p = np.where(ambiguous[:, None], second_p, np.nan)
    second_r = np.where(ambiguous[:, None, None], second_r, np.nan)
    base = batch_result(first_r, first_p, status=np.where(ambiguous, "ambiguous", "ok"))
    return PoseResult(
        base.pose,
        base.reprojection_rms,
        base.ok,
        base.status,
        "ml",
        base.points,
        base.covariance,
        Pose(second_r, second_p),
    )


def test_an_ambiguous_stretch_is_reported_ambiguous_then_the_first_ok_frame_kills_the_wrong_branch():
    # 30 frames with both branches moving alike (the motion cannot tell them apart), then ok frames.
    times = np.arange(60) / RATE
    rotations, positions = _walk(times)
    ambiguous = times < 1.0
    out = track(times, _results(times, rotations, positions, ambiguous), alternative_covariances=_second(times.size))
    # Both tracks, no confident pose: the two branches weigh the same, the status says so, the
    # alternative is the other branch, and the covariance spans both (the truth within it).
    assert (out.status[ambiguous] == "ambiguous").all() and (out.hypotheses[ambiguous] == 2).all()
    np.testing.assert_allclose(out.probabilities[ambiguous], 0.5, atol=1e-6)
    error = np.minimum(
        np.linalg.norm(out.poses.position - positions, axis=1),
        np.linalg.norm(out.alternatives.position - positions, axis=1),
    )
    assert error[ambiguous].max() < 1e-3
    assert (nees(out.poses[ambiguous], out.covariances[ambiguous], Pose(rotations, positions)[ambiguous]) < 12.6).all()
    # The first ok frame (the true pose alone) is an outlier to the wrong branch: dead at once.
    first = np.flatnonzero(~ambiguous)[0]
    assert (out.status[first:] == "tracked").all() and (out.hypotheses[first:] == 1).all()
    assert np.linalg.norm(out.poses.position[first:] - positions[first:], axis=1).max() < 1e-3
    # In hindsight, the smoother reports the ambiguous frames on the surviving branch.
    smoothed = track(
        times,
        _results(times, rotations, positions, ambiguous),
        smooth=True,
        alternative_covariances=_second(times.size),
    )
    assert (smoothed.status == "tracked").all()
    assert np.linalg.norm(smoothed.poses.position - positions, axis=1).max() < 1e-3


@pytest.mark.parametrize("seed", range(5))
def test_a_wrong_branch_listed_first_dies_within_a_bounded_time(seed):
    # A noisy walk whose frames are mostly ambiguous (the wrong pose first, as a solver that picks
    # the wrong minimum gives it), one in four ok, starting ambiguous: both branches start, the
    # wrong one may lead, but it is gone at the first ok frame and never reported as confident.
    rng = np.random.default_rng(seed)
    times = np.arange(240) / RATE
    rotations, positions = _walk(times)
    ambiguous = np.arange(times.size) % 4 != 0
    ambiguous[0] = True
    out = track(
        times, _results(times, rotations, positions, ambiguous, rng), alternative_covariances=_second(times.size)
    )
    error = np.linalg.norm(out.poses.position - positions, axis=1)
    confident = ~np.isin(out.status, ("ambiguous", "lost"))
    # 1 cm pose noise: a confident pose within 5 cm (the largest over seeds 0-9: 2.3-3.1 cm).
    assert error[confident].max() < 0.05
    # Two hypotheses alive over the first 4 ambiguous frames, none after the first ok frame.
    assert (out.hypotheses[:4] == 2).all() and (out.status[:4] == "ambiguous").all()
    assert (out.hypotheses[4:] == 1).all()


def test_the_right_branch_survives_a_drop_out_and_the_wrong_one_dies():
    # Tracked for 2 s, out of view for 1 s, then back in ambiguous frames, the wrong pose first,
    # one in four ok: across the drop-out the prediction (its position spread grown to some 60 cm)
    # cannot tell the branches apart, so both live, and the right one is still there when the
    # first ok frame decides.
    times = np.arange(150) / RATE
    rotations, positions = _walk(times)
    ambiguous = (times >= 3.0) & (np.arange(times.size) % 4 != 0)
    results = _results(times, rotations, positions, ambiguous)
    gone = (times >= 2.0) & (times < 3.0)
    status = np.where(gone, "degenerate", results.status)
    results = PoseResult(
        results.pose,
        results.reprojection_rms,
        status == "ok",
        status,
        "ml",
        results.points,
        results.covariance,
        results.alternative,
    )
    out = track(times, results, alternative_covariances=_second(times.size))
    back = times >= 3.0
    assert np.isin(out.status[gone], ("predicted", "lost")).all()
    # The first ok frame decides the branch, the second ends the doubt (doubt_ok_frames).
    decided, confirmed = np.flatnonzero(back & ~ambiguous)[:2]
    assert out.hypotheses[np.flatnonzero(back)[0]] == 2
    assert (out.hypotheses[decided:] == 1).all() and (out.status[confirmed:] == "tracked").all()
    assert (out.status[decided:confirmed] == "ambiguous").all()
    assert np.linalg.norm(out.poses.position[decided:] - positions[decided:], axis=1).max() < 1e-3
    # Before it, the wrong branch may lead, but never as a confident pose.
    wrong = np.linalg.norm(out.poses.position - positions, axis=1) > 0.1
    assert (out.status[wrong & back] == "ambiguous").all()


@pytest.mark.slow
def test_the_nees_of_a_long_static_scene_is_within_the_chi_square_expectation():
    # 10 s of a still camera at 30 Hz, each pose noisy at its covariance: the filter's and the
    # smoother's NEES means over seeds 0-4, at most the chi-square mean 6 (below it: the process
    # noise of a moving camera, absent here, widens the covariance). Measured over seeds 0-9:
    # filter 4.74-5.51 (mean 5.15), smoother 4.17-5.06 (4.50); bounds that range +- 0.4.
    times = np.arange(300) / RATE
    truth = Pose(
        np.broadcast_to(rot.from_euler(np.pi, 0.1, 0.2), (times.size, 3, 3)),
        np.broadcast_to([2.0, 2.0, 1.4], (times.size, 3)),
    )
    filters, smoothers = [], []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        noise = rng.multivariate_normal(np.zeros(6), POSE_COVARIANCE, times.size)
        results = batch_result(rot.from_rotvec(noise[:, :3]) @ truth.rotation, truth.position + noise[:, 3:])
        filtered = track(times, results)
        filters.append(np.mean(nees(filtered.poses, filtered.covariances, truth)))
        smoothed = track(times, results, smooth=True)
        smoothers.append(np.mean(nees(smoothed.poses, smoothed.covariances, truth)))
    assert 4.3 < min(filters) and max(filters) < 5.9, filters
    assert 3.8 < min(smoothers) and max(smoothers) < 5.5, smoothers
    assert np.mean(smoothers) < np.mean(filters) < 6.0, (filters, smoothers)


def test_birth_probability_sets_the_odds_of_a_line_born_from_refused_poses():
    times = np.arange(70) / RATE
    rotations, positions = _walk(times)
    measured = positions.copy()
    measured[60:] += (2.0, 0.0, 0.0)
    for birth in (1e-3, 1e-2):
        out = track(times, batch_result(rotations, measured), tracker=Tracker(birth_probability=birth))
        # At the first refused pose, the new line against the old one: birth (1 - p) / p.
        odds = birth * (1 - 0.02) / 0.02
        assert out.probabilities[60] == pytest.approx(1 / (1 + odds), rel=1e-9)
        assert out.hypotheses[60] == 2


def test_confidence_and_lost_sigma_set_the_statuses():
    times = np.arange(60) / RATE
    rotations, positions = _walk(times)
    ambiguous = times < 1.0
    results = _results(times, rotations, positions, ambiguous)
    # Equal branches: "ambiguous" under any confidence above one half, never at or below it.
    second = _second(times.size)
    assert (
        track(times, results, tracker=Tracker(confidence=0.4), alternative_covariances=second).status[ambiguous]
        == "tracked"
    ).all()
    assert (
        track(times, results, tracker=Tracker(confidence=0.6), alternative_covariances=second).status[ambiguous]
        == "ambiguous"
    ).all()
    gone = np.where(times > 0.5, "degenerate", "ok")
    lost = track(times, batch_result(rotations, positions, status=gone), tracker=Tracker(lost_sigma=0.05))
    kept = track(times, batch_result(rotations, positions, status=gone), tracker=Tracker(lost_sigma=50.0))
    assert "lost" in lost.status and "lost" not in kept.status


def test_outlier_probability_weighs_the_child_that_takes_no_pose():
    # One pose a little beyond the gate: the track refuses it; its probability against the line
    # born from it rises with the outlier prior (the likelier an outlier, the less a new line).
    times = np.arange(40) / RATE
    rotations, positions = _walk(times)
    measured = positions.copy()
    measured[30] += (0.2, 0.0, 0.0)
    probabilities = [
        track(times, batch_result(rotations, measured), tracker=Tracker(outlier_probability=p)).probabilities[30]
        for p in (0.02, 0.2)
    ]
    for p, probability in zip((0.02, 0.2), probabilities):
        assert probability == pytest.approx(1 / (1 + 1e-3 * (1 - p) / p), rel=1e-9)
    assert probabilities[1] > probabilities[0]


def test_an_alternative_covariance_is_taken_for_the_second_pose():
    rotations, positions = _walk(np.zeros(1))
    result = frame_result(
        rotations[0],
        positions[0],
        status="ambiguous",
        alternative=Pose(rot.from_rotvec(TURN) @ rotations[0], positions[0] + OFFSET),
    )
    # Wells apart (squared Mahalanobis distance over 1000, beyond one_well_distance): two branches.
    own = np.diag([2e-4] * 3 + [5e-4] * 3)
    given, bound = Tracker(), Tracker()
    given.update(0.0, result, alternative_covariance=own)
    bound.update(0.0, result)
    second = [h for h in given.state.hypotheses if np.linalg.norm(h.motion.position - positions[0]) > 0.1]
    np.testing.assert_allclose(second[0].motion.covariance[:6, :6], own)
    # Without it, a bound of the first pose's: 4 times its largest eigenvalue, per block.
    second = [h for h in bound.state.hypotheses if np.linalg.norm(h.motion.position - positions[0]) > 0.1]
    np.testing.assert_allclose(second[0].motion.covariance[:6, :6], 4e-4 * np.eye(6))
    with pytest.raises(Exception, match="alternative_covariance"):
        Tracker().update(0.0, result, alternative_covariance=-own)
    with pytest.raises(Exception, match="alternative_covariances"):
        track(np.zeros(1), batch_result(rotations, positions), alternative_covariances=np.zeros((2, 6, 6)))


def test_the_pixels_likelihood_ratio_weighs_the_two_wells():
    rotations, positions = _walk(np.zeros(1))
    own = np.diag([2e-4] * 3 + [5e-4] * 3)

    def weights(likelihood):
        result = PoseResult(
            Pose(rotations[0], positions[0]),
            0.0,
            False,
            "ambiguous",
            "ml",
            np.zeros((4, 2)),
            POSE_COVARIANCE,
            Pose(rot.from_rotvec(TURN) @ rotations[0], positions[0] + OFFSET),
            own,
            1.0,
            likelihood,
        )
        tracker = Tracker()
        tracker.update(0.0, result)
        near = [h for h in tracker.state.hypotheses if np.linalg.norm(h.motion.position - positions[0]) < 0.1]
        far = [h for h in tracker.state.hypotheses if np.linalg.norm(h.motion.position - positions[0]) > 0.1]
        # The result's own second covariance is taken when no other is given.
        np.testing.assert_allclose(far[0].motion.covariance[:6, :6], own)
        return np.exp(near[0].log_weight), np.exp(far[0].log_weight)

    # Each well's weight is its pixels' likelihood times its volume, sqrt(det P) (docs/tracking.md).
    volume = np.sqrt(np.linalg.det(own) / np.linalg.det(POSE_COVARIANCE))
    for likelihood in (1.0, 0.05):
        near, far = weights(likelihood)
        np.testing.assert_allclose(far / near, likelihood * volume, rtol=1e-9)
    # Without a ratio (a result made elsewhere) the two are weighed by their covariances only.
    near, far = weights(float("nan"))
    np.testing.assert_allclose(far / near, 1.0, rtol=1e-9)
