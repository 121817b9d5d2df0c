"""The tracker's settings as one value (`TrackerOptions`) and the two wells of an ambiguous frame
taken as one measurement when they lie close (`one_well_distance`)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from vlcpose import Luminaire, NonFiniteError, OptionError, Pose, ShapeError, Tracker, TrackerOptions, track
from vlcpose.model import rotation as rot
from vlcpose.sim import alternative_covariances, record, solve_recording
from vlcpose.tracking import nees

from .test_tracking import POSE_COVARIANCE, RATE, _walk, batch_result, frame_result


def test_options_and_keywords_set_the_same_tracker():
    times = np.arange(40) / RATE
    rotations, positions = _walk(times)
    results = batch_result(rotations, positions + np.random.default_rng(3).normal(0, 0.01, positions.shape))
    by_keyword = track(times, results, tracker=Tracker(acceleration_density=0.1))
    by_options = track(times, results, options=TrackerOptions(acceleration_density=0.1))
    by_tracker = track(times, results, tracker=Tracker(options=TrackerOptions(acceleration_density=0.1)))
    default = track(times, results)
    np.testing.assert_array_equal(by_keyword.covariances, by_options.covariances)
    np.testing.assert_array_equal(by_keyword.poses.position, by_tracker.poses.position)
    # The setting is taken: a smaller acceleration density, a smaller covariance.
    assert np.trace(by_options.covariances[-1]) < np.trace(default.covariances[-1])
    assert Tracker(options=TrackerOptions(gyro_sigma=0.1)).gyro_sigma == 0.1
    assert Tracker().options.lost_sigma == TrackerOptions().lost_sigma == 0.5


def test_a_setting_given_twice_or_unknown_raises_naming_it():
    with pytest.raises(OptionError, match="confidence"):
        Tracker(options=TrackerOptions(confidence=0.9), confidence=0.8)
    with pytest.raises(OptionError, match="acceleration_densty"):
        Tracker(acceleration_densty=0.1)
    with pytest.raises(OptionError, match="options"):
        Tracker(options={"confidence": 0.9})
    times = np.arange(2) / RATE
    rotations, positions = _walk(times)
    with pytest.raises(OptionError, match="options"):
        track(times, batch_result(rotations, positions), tracker=Tracker(), options=TrackerOptions())
    with pytest.raises(NonFiniteError, match="one_well_distance"):
        TrackerOptions(one_well_distance=-1.0)


def test_a_kept_state_resumes_with_its_options():
    tracker = Tracker(options=TrackerOptions(acceleration_density=0.2))
    rotations, positions = _walk(np.zeros(1))
    tracker.update(0.0, frame_result(rotations[0], positions[0]))
    resumed = replace(tracker, state=tracker.state)
    assert resumed.options is tracker.options and resumed.state is tracker.state


def _two_wells(offset: float):
    """An ambiguous frame whose second pose lies `offset` m from the first (turned 1 degree)."""
    rotations, positions = _walk(np.zeros(1))
    second = Pose(rot.from_rotvec((np.radians(1.0), 0.0, 0.0)) @ rotations[0], positions[0] + (0.0, offset, 0.0))
    return frame_result(rotations[0], positions[0], status="ambiguous", alternative=second), positions[0], second


def test_two_close_wells_are_one_measurement_their_mixture():
    # 5 cm apart at 1 cm each: squared Mahalanobis distance 12.5 + the turn's, within 500.
    result, first, second = _two_wells(0.05)
    merged = Tracker()
    merged.update(0.0, result, alternative_covariance=POSE_COVARIANCE)
    (only,) = merged.state.hypotheses
    np.testing.assert_allclose(only.motion.position, 0.5 * (first + second.position), atol=1e-12)
    assert rot.angle_between(only.motion.rotation, result.pose.rotation) == pytest.approx(np.radians(0.5), rel=1e-9)
    half = 0.5 * np.concatenate((rot.to_rotvec(second.rotation @ result.pose.rotation.T), second.position - first))
    np.testing.assert_allclose(only.motion.covariance[:6, :6], POSE_COVARIANCE + np.outer(half, half), atol=1e-12)
    # Without the mechanism (a distance below theirs), two branches, each at its own well.
    split = Tracker(one_well_distance=1.0)
    split.update(0.0, result, alternative_covariance=POSE_COVARIANCE)
    assert len(split.state.hypotheses) == 2
    # Far apart (80 cm), two branches with the default.
    far, _, _ = _two_wells(0.8)
    apart = Tracker()
    apart.update(0.0, far, alternative_covariance=POSE_COVARIANCE)
    assert len(apart.state.hypotheses) == 2


@pytest.mark.parametrize("seed", range(4))
def test_close_wells_as_one_measurement_keep_the_tilted_panel_more_honest(seed):
    # docs/tracking.md's hard recording, 20 s: a walker under a 40 x 20 cm panel tilted 30
    # degrees at 1.5 px, a fifth of the frames ambiguous. Measured over seeds 0-7, the filter's
    # NEES mean: 7.5-8.8 with the close wells as one measurement, 8.1-25.1 as two branches (higher
    # on every seed).
    tilted = Luminaire.rectangle(0.4, 0.2, (2.5, 2.5, 3.0), 30.0, (0.0, 1.0, 0.0))
    recording = record("walking", 20.0, 30, seed, sigma_px=1.5, luminaire=tilted)
    results = solve_recording(recording)
    second = alternative_covariances(recording, results)
    means = []
    for distance in (TrackerOptions().one_well_distance, 1.0):
        out = track(
            recording.times, results, alternative_covariances=second, options=TrackerOptions(one_well_distance=distance)
        )
        running = out.status != "waiting"
        means.append(float(np.nanmean(nees(out.poses[running], out.covariances[running], recording.poses[running]))))
    merged, split = means
    assert merged < split, (seed, means)
    assert merged < 9.5, (seed, means)


def _after_a_jump(offset, pose_dof):
    """The tracker after 10 still frames and an 11th `offset` (3,) m away: its position covariance."""
    tracker = Tracker(pose_dof=pose_dof)
    rotation = rot.from_rotvec(np.array([np.pi, 0.0, 0.0]))
    for k in range(10):
        tracker.update(k / RATE, frame_result(rotation, np.array([2.0, 2.0, 1.4])))
    tracker.update(10 / RATE, frame_result(rotation, np.array([2.0, 2.0, 1.4]) + offset))
    return tracker.state.hypotheses[0].motion.covariance[3:6, 3:6]


def test_a_pose_far_from_the_prediction_is_taken_at_the_student_t_covariance():
    # 10 frames of 1 cm poses, then one 6 cm off along x: inside the gate (27.9) but its
    # normalised square (about 12) past its 6 degrees of freedom, so with pose_dof 15 it is
    # taken at (15 + r) / 21 times its covariance and leaves a wider posterior than a Gaussian's.
    heavy, gaussian = _after_a_jump(np.array([0.06, 0, 0]), 15.0), _after_a_jump(np.array([0.06, 0, 0]), math.inf)
    assert heavy[0, 0] > 1.05 * gaussian[0, 0]
    # A pose where the prediction expects it (r below 6) is taken at its own covariance either way.
    near, plain = _after_a_jump(np.array([0.03, 0, 0]), 15.0), _after_a_jump(np.array([0.03, 0, 0]), math.inf)
    np.testing.assert_array_equal(near, plain)


@pytest.mark.parametrize("value", [0.0, -3.0, math.nan, "many"])
def test_pose_dof_must_be_positive(value):
    with pytest.raises((OptionError, NonFiniteError, ShapeError), match="pose_dof"):
        TrackerOptions(pose_dof=value)
