"""A track that cannot place an ambiguous frame says so (`doubt_unplaced`, docs/tracking.md, "The
bank of hypotheses", item 5): "ambiguous" from such a frame until an "ok" frame is taken in, and on
a small tilted panel without an IMU its confident frames meet issue 38's bounds, which the filter
without the doubt fails."""

import numpy as np
import pytest

from vlcpose import Luminaire, OptionError, Pose, PoseResult, TrackerOptions, track
from vlcpose.model import rotation as rot
from vlcpose.sim import alternative_covariances, record, solve_recording

from .test_tracking import POSE_COVARIANCE, RATE, _walk, batch_result

UNCONFIDENT = ("ambiguous", "lost", "waiting")
YAW_1_DEGREE = (0.0, 0.0, np.radians(1.0))


def _stretch(times, rotations, positions, ambiguous, gone, offset, turn=YAW_1_DEGREE):
    """ "ok" frames of the true pose; "ambiguous" where `ambiguous`, the second pose `offset` (3,) m
    away and turned by the world-frame rotation vector `turn` (rad; 1 degree about the vertical);
    no pose where `gone`."""
    status = np.where(gone, "degenerate", np.where(ambiguous, "ambiguous", "ok"))
    base = batch_result(rotations, positions, status=status)
    second_r = rot.from_rotvec(np.broadcast_to(turn, positions.shape)) @ rotations
    second_p = np.where(ambiguous[:, None], positions + offset, np.nan)
    second_r = np.where(ambiguous[:, None, None], second_r, np.nan)
    return PoseResult(
        base.pose, base.reprojection_rms, base.ok, status, "ml", base.points, base.covariance, Pose(second_r, second_p)
    )


def test_an_ambiguous_frame_the_track_cannot_place_makes_it_doubt_until_an_ok_frame():
    # 1 s of ok frames, 0.5 s of ambiguous frames whose second pose lies 3 cm off (inside the gate
    # of the 1 cm poses: the motion cannot tell which is the camera), 0.3 s without a pose, then ok.
    times = np.arange(75) / RATE
    rotations, positions = _walk(times)
    ambiguous = (times >= 1.0) & (times < 1.5)
    gone = (times >= 1.5) & (times < 1.8)
    results = _stretch(times, rotations, positions, ambiguous, gone, np.array([0.03, 0.0, 0.0]))
    second = np.broadcast_to(POSE_COVARIANCE, (times.size, 6, 6))
    out = track(times, results, alternative_covariances=second)
    back = np.flatnonzero(times >= 1.8)
    assert (out.status[times < 1.0] == "tracked").all()
    assert (out.status[ambiguous | gone] == "ambiguous").all()
    # Two ok frames end the doubt (doubt_ok_frames), one with doubt_ok_frames=1.
    assert out.status[back[0]] == "ambiguous" and (out.status[back[1:]] == "tracked").all()
    once = track(times, results, alternative_covariances=second, options=TrackerOptions(doubt_ok_frames=1))
    assert (once.status[ambiguous | gone] == "ambiguous").all() and (once.status[back] == "tracked").all()
    # The smoother's hindsight tells branches apart, not where the frames could not place the
    # camera: those frames stay "ambiguous" in it too.
    # Nor do the later frames, which share the earlier ones' bias there, make the pose surer: the
    # smoother keeps the filter's covariance on those frames.
    smoothed = track(times, results, alternative_covariances=second, smooth=True)
    doubted = ambiguous | gone
    doubted[back[0]] = True
    assert (smoothed.status[doubted] == "ambiguous").all() and smoothed.status[back[1]] == "tracked"
    np.testing.assert_array_equal(smoothed.covariances[doubted], out.covariances[doubted])
    # Elsewhere, before the last frame (the filter's own), hindsight narrows it.
    others = ~doubted & (times < times[-1])
    narrowed = np.trace(smoothed.covariances[others], axis1=1, axis2=2) < np.trace(
        out.covariances[others], axis1=1, axis2=2
    )
    assert narrowed.all()
    # Without the doubt, the same frames are "tracked" (one hypothesis, probability 1) and
    # "predicted": the flag is what made them "ambiguous".
    plain = track(times, results, alternative_covariances=second, options=TrackerOptions(doubt_unplaced=False))
    assert (plain.status[ambiguous] == "tracked").all() and (plain.status[gone] == "predicted").all()
    # Statuses only: the poses and covariances are the same.
    np.testing.assert_array_equal(out.poses.position, plain.poses.position)
    np.testing.assert_array_equal(out.covariances, plain.covariances)


def test_an_ambiguous_frame_the_track_can_place_leaves_it_confident():
    # The second pose 80 cm off: far outside the gate, the motion places the frame.
    times = np.arange(60) / RATE
    rotations, positions = _walk(times)
    ambiguous = times >= 1.0
    results = _stretch(times, rotations, positions, ambiguous, np.zeros(times.size, bool), np.array([0.0, 0.8, 0.0]))
    out = track(times, results, alternative_covariances=np.broadcast_to(POSE_COVARIANCE, (times.size, 6, 6)))
    assert (out.status == "tracked").all()


def test_doubt_unplaced_must_be_a_bool():
    with pytest.raises(OptionError, match="doubt_unplaced"):
        TrackerOptions(doubt_unplaced="yes")


@pytest.mark.parametrize("value", [0, 1.5, True, "2"])
def test_doubt_ok_frames_must_be_a_positive_integer(value):
    with pytest.raises(OptionError, match="doubt_ok_frames"):
        TrackerOptions(doubt_ok_frames=value)


def test_a_valley_taken_as_one_measurement_makes_the_track_doubt():
    # The second pose 3 cm off at the pose's own covariance: the two wells close (squared
    # Mahalanobis 4.5 at the sum of their covariances), one measurement, their mixture. A valley's
    # two ends: the track doubts, although a gate as tight as 1e-3 would refuse the second end.
    times = np.arange(60) / RATE
    rotations, positions = _walk(times)
    ambiguous = (times >= 1.0) & (times < 1.3)
    results = _stretch(times, rotations, positions, ambiguous, np.zeros(times.size, bool), np.array([0.03, 0, 0]))
    second = np.broadcast_to(POSE_COVARIANCE, (times.size, 6, 6))
    tight = TrackerOptions(gate_probability=1e-3)
    out = track(times, results, alternative_covariances=second, options=tight)
    assert (out.status[ambiguous] == "ambiguous").all()
    # Taken as two branches (one_well_distance 1), the second end is refused by that gate: placed.
    apart = TrackerOptions(gate_probability=1e-3, one_well_distance=1.0)
    branches = track(times, results, alternative_covariances=second, options=apart)
    assert (branches.status[ambiguous] != "ambiguous").all()


def test_gravity_places_a_valley_whose_ends_differ_in_tilt():
    # The valley's second end tilted 5 degrees (squared Mahalanobis about 45 from the first: still
    # one measurement). Without an IMU the track doubts; with gravity readings the prediction's
    # tilt rules that end out (on the rotation alone: 3 degrees of freedom) and places the frame.
    times = np.arange(60) / RATE
    rotations, positions = _walk(times)
    ambiguous = (times >= 1.0) & (times < 1.3)
    turn = (np.radians(5.0), 0.0, 0.0)
    results = _stretch(times, rotations, positions, ambiguous, np.zeros(times.size, bool), np.array([0.03, 0, 0]), turn)
    second = np.broadcast_to(POSE_COVARIANCE, (times.size, 6, 6))
    gravity = np.einsum("nji,j->ni", rotations, [0.0, 0.0, -1.0])
    blind = track(times, results, alternative_covariances=second)
    sensed = track(times, results, alternative_covariances=second, gravity=gravity)
    assert (blind.status[ambiguous] == "ambiguous").all()
    assert (sensed.status[ambiguous] == "tracked").all()
    # A tilt within the gravity's 1 degree: gravity cannot tell the ends apart, the track doubts.
    level = _stretch(times, rotations, positions, ambiguous, np.zeros(times.size, bool), np.array([0.03, 0, 0]))
    assert (track(times, level, alternative_covariances=second, gravity=gravity).status[ambiguous] == "ambiguous").all()


@pytest.mark.slow
def test_on_a_small_tilted_panel_the_frames_the_filter_calls_confident_meet_issue_38s_bounds():
    # 20 s walking under docs/tracking.md's tilted panel at 1.5 px, no IMU, seeds 0-4. Measured
    # over seeds 0-9 (confident frames against the solver's ok frames): with the doubt, RMS
    # 0.57-0.65 of the per-frame ok RMS and max 1.5-2.4 times it; without it, RMS 0.85-1.25 and
    # max 4.0-8.7 times, above issue 38's bounds (RMS at most 1, max at most 6) on 7 of 10 seeds,
    # seed 1 among them (1.20 and 8.7).
    tilted = Luminaire.rectangle(0.4, 0.2, (2.5, 2.5, 3.0), 30.0, (0.0, 1.0, 0.0))
    for seed in range(5):
        recording = record("walking", 20.0, RATE, seed, sigma_px=1.5, luminaire=tilted)
        result = solve_recording(recording)
        second = alternative_covariances(recording, result)
        frame_error = np.linalg.norm(result.pose.position - recording.poses.position, axis=1)
        frame_rms = np.sqrt(np.mean(frame_error[result.ok] ** 2))
        solved = np.isin(result.status, ("ok", "ambiguous"))
        ratios = []
        for doubt in (True, False):
            out = track(
                recording.times, result, alternative_covariances=second, options=TrackerOptions(doubt_unplaced=doubt)
            )
            error = np.linalg.norm(out.poses.position - recording.poses.position, axis=1)
            confident = solved & ~np.isin(out.status, UNCONFIDENT)
            ratios.append((np.sqrt(np.mean(error[confident] ** 2)) / frame_rms, error[confident].max() / frame_rms))
        (rms, peak), (plain_rms, plain_peak) = ratios
        assert rms <= 1.0 and peak <= 6.0, f"seed {seed}: RMS {rms:.2f}, max {peak:.2f} times the per-frame RMS"
        if seed == 1:
            assert plain_rms > 1.0 and plain_peak > 6.0, f"seed 1 without the doubt: {plain_rms:.2f}, {plain_peak:.2f}"
