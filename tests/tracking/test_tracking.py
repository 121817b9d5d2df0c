"""The tracker: exact on noise-free constant-velocity motion, the smoother against batch least
squares, consistency (NEES), its invariants, drop-outs, outliers, ambiguity, wrap-around, bad input."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

import vlcpose
from vlcpose import Pose, PoseResult, TrackerOptions
from vlcpose.errors import NonFiniteError, OptionError, ShapeError
from vlcpose.model import rotation as rot
from vlcpose.tracking import Tracker, chi_square_quantile_6, nees, pose_errors, track

from ..conftest import SMALL_POSITION

RATE = 30.0
POSE_COVARIANCE = np.diag([1e-4] * 3 + [1e-4] * 3)


def frame_result(rotation, position, covariance=POSE_COVARIANCE, status="ok", alternative=None) -> PoseResult:
    """One frame's result as `solve` gives it."""
    return PoseResult(
        Pose(rotation, position), 0.0, status == "ok", status, "ml", np.zeros((4, 2)), covariance, alternative
    )


def batch_result(rotations, positions, covariance=POSE_COVARIANCE, status=None) -> PoseResult:
    count = positions.shape[0]
    status = np.full(count, "ok", dtype="<U16") if status is None else np.asarray(status, dtype="<U16")
    return PoseResult(
        Pose(rotations, positions),
        np.zeros(count),
        status == "ok",
        status,
        "ml",
        np.zeros((count, 4, 2)),
        np.broadcast_to(covariance, (count, 6, 6)).copy(),
        Pose(np.full((count, 3, 3), np.nan), np.full((count, 3), np.nan)),
    )


def constant_velocity(times, rotation0, position0, angular_velocity, velocity):
    """Truth: world-frame angular velocity and velocity held: (T, 3, 3), (T, 3)."""
    rotations = rot.from_rotvec(np.outer(times, angular_velocity)) @ rotation0
    return rotations, position0 + np.outer(times, velocity)


def test_noise_free_constant_velocity_converges_to_the_truth():
    times = np.arange(300) / RATE
    w, v = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.2, -0.1])
    rotations, positions = constant_velocity(times, rot.from_euler(0.3, -0.2, 1.0), np.array([1.0, 2.0, 1.5]), w, v)
    out = track(times, batch_result(rotations, positions))
    assert (out.status == "tracked").all()
    assert np.abs(out.poses.position[-1] - positions[-1]).max() < 1e-12
    assert rot.angle_between(out.poses.rotation[-1], rotations[-1]) < 1e-12
    assert np.abs(out.velocities[-1] - v).max() < 1e-9
    assert np.abs(out.angular_velocities[-1] - w).max() < 1e-9


def _batch_least_squares(times, measured, covariance, tracker: Tracker):
    """The positions and velocities minimising the model's whole negative log likelihood: the
    first position's measurement with the velocity's initial spread as the prior, white
    acceleration between frames, each later position measured."""
    count = times.size
    rows, weights, targets = [], [], []

    def add(row, target, information):
        rows.append(row)
        targets.append(target)
        weights.append(information)

    for k in range(count):
        row = np.zeros((3, 6 * count))
        row[:, 6 * k : 6 * k + 3] = np.eye(3)
        add(row, measured[k], np.linalg.inv(covariance))
    row = np.zeros((3, 6 * count))
    row[:, 3:6] = np.eye(3)
    add(row, np.zeros(3), np.eye(3) / tracker.initial_velocity_sigma**2)
    for k in range(count - 1):
        dt = times[k + 1] - times[k]
        q = tracker.acceleration_density
        noise = np.block(
            [[q * dt**3 / 3 * np.eye(3), q * dt**2 / 2 * np.eye(3)], [q * dt**2 / 2 * np.eye(3), q * dt * np.eye(3)]]
        )
        row = np.zeros((6, 6 * count))
        transition = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
        row[:, 6 * (k + 1) : 6 * (k + 2)] = np.eye(6)
        row[:, 6 * k : 6 * (k + 1)] = -transition
        add(row, np.zeros(6), np.linalg.inv(noise))
    a = np.concatenate(rows)
    b = np.concatenate(targets)
    information = np.zeros((a.shape[0], a.shape[0]))
    start = 0
    for w in weights:
        information[start : start + w.shape[0], start : start + w.shape[0]] = w
        start += w.shape[0]
    solution = np.linalg.solve(a.T @ information @ a, a.T @ information @ b)
    return solution.reshape(count, 2, 3)


def test_rts_smoother_on_a_linear_case_is_batch_least_squares():
    # The rotation held at the identity and measured exactly: only the linear position part moves.
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.02, 0.05, 25))
    positions = np.outer(times, (0.4, -0.3, 0.1)) + rng.normal(0, 0.01, (25, 3))
    covariance = np.diag([1e-6] * 3 + [1e-4] * 3)
    tracker = Tracker(acceleration_density=0.5)
    out = track(
        times, batch_result(np.broadcast_to(np.eye(3), (25, 3, 3)), positions, covariance), smooth=True, tracker=tracker
    )
    expected = _batch_least_squares(times, positions, covariance[3:, 3:], tracker)
    assert out.smoothed
    np.testing.assert_allclose(out.poses.position, expected[:, 0], atol=1e-10)
    np.testing.assert_allclose(out.velocities, expected[:, 1], atol=1e-8)


def _model_truth(rng, count, dt, tracker: Tracker):
    """A trajectory drawn from the tracker's own model: white angular and linear acceleration."""
    rotation, position = rot.from_rotvec(rng.normal(0, 1, 3)), rng.uniform(0, 3, 3)
    angular, velocity = rng.normal(0, 0.3, 3), rng.normal(0, 0.5, 3)
    rotations, positions = [], []
    for _ in range(count):
        rotations.append(rotation)
        positions.append(position)
        # The exact discretisation of integrated white noise, per axis: (pose, rate) jointly.
        factor = np.linalg.cholesky(np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]))
        draw_angle = np.sqrt(tracker.angular_acceleration_density) * rng.normal(0, 1, (3, 2)) @ factor.T
        draw_line = np.sqrt(tracker.acceleration_density) * rng.normal(0, 1, (3, 2)) @ factor.T
        rotation = rot.from_rotvec(angular * dt + draw_angle[:, 0]) @ rotation
        angular = angular + draw_angle[:, 1]
        position = position + velocity * dt + draw_line[:, 0]
        velocity = velocity + draw_line[:, 1]
    return np.array(rotations), np.array(positions)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11])
def test_nees_of_the_last_frame_is_chi_square(seed):
    # One independent run per sample (frames of one run are correlated): the NEES of each run's
    # last frame is chi-square with 6 degrees of freedom when the filter's covariance is honest.
    rng = np.random.default_rng(seed)
    tracker, runs, frames = Tracker(angular_acceleration_density=0.5, acceleration_density=0.5), 150, 30
    covariance = np.diag([4e-4] * 3 + [1e-4] * 3)
    last = []
    for _ in range(runs):
        rotations, positions = _model_truth(rng, frames, 1 / RATE, tracker)
        noisy = rot.from_rotvec(rng.multivariate_normal(np.zeros(3), covariance[:3, :3], frames)) @ rotations
        measured = positions + rng.multivariate_normal(np.zeros(3), covariance[3:, 3:], frames)
        out = track(np.arange(frames) / RATE, batch_result(noisy, measured, covariance), tracker=tracker)
        last.append(nees(out.poses[-1:], out.covariances[-1:], Pose(rotations[-1:], positions[-1:]))[0])
    low, high = chi2.ppf([0.0005, 0.9995], 6 * runs) / runs
    assert low < np.mean(last) < high, f"seed {seed}: NEES mean {np.mean(last):.3f} outside [{low:.3f}, {high:.3f}]"


@pytest.mark.slow
def test_a_still_camera_is_averaged_by_the_filter_and_more_by_the_smoother_as_their_covariances_say():
    # 30 still cameras, 50 independent frames each, under a still camera's model: at the middle
    # frame the filter has averaged 26 frames, the smoother all 50 (each fits a line: the
    # velocity is unknown at the start).
    rng = np.random.default_rng(0)
    # Gaussian poses (pose_dof inf): the linear filter whose covariance the data do not change.
    tracker = Tracker(angular_acceleration_density=1e-8, acceleration_density=1e-8, pose_dof=math.inf)
    runs, frames = 30, 50
    covariance = np.diag([4e-4] * 3 + [1e-4] * 3)
    times, middle = np.arange(frames) / RATE, frames // 2
    squares, last_equal, nees_filter, nees_smoother, spread = [], [], [], [], []
    for _ in range(runs):
        rotation, position = rot.from_rotvec(rng.normal(0, 1, 3)), rng.uniform(0, 3, 3)
        noisy = rot.from_rotvec(rng.multivariate_normal(np.zeros(3), covariance[:3, :3], frames)) @ rotation
        measured = position + rng.multivariate_normal(np.zeros(3), covariance[3:, 3:], frames)
        result = batch_result(noisy, measured, covariance)
        filtered = track(times, result, tracker=tracker)
        smoothed = track(times, result, tracker=tracker, smooth=True)
        truth = Pose(rotation[None], position[None])
        squares.append(
            [
                np.sum((p - position) ** 2)
                for p in (measured[middle], filtered.poses.position[middle], smoothed.poses.position[middle])
            ]
        )
        last_equal.append(np.array_equal(filtered.poses.position[-1], smoothed.poses.position[-1]))
        nees_filter.append(
            nees(filtered.poses[middle : middle + 1], filtered.covariances[middle : middle + 1], truth)[0]
        )
        nees_smoother.append(
            nees(smoothed.poses[middle : middle + 1], smoothed.covariances[middle : middle + 1], truth)[0]
        )
        spread.append(
            np.sqrt(np.trace(smoothed.covariances[middle, 3:, 3:]) / np.trace(filtered.covariances[middle, 3:, 3:]))
        )
    frame, filter_error, smoother_error = np.sqrt(np.mean(squares, axis=0))
    # Seed 0 (seeds 0-9 in brackets; each bound 10 % past the worst): the filter's error is 0.35
    # of a frame's (0.33-0.43), the smoother's 0.12 (0.12-0.155), and the smoother's over the
    # filter's 0.34 (0.33-0.45) where their covariances say 0.371.
    assert filter_error < 0.48 * frame and smoother_error < 0.17 * frame
    assert np.ptp(spread) < 1e-9 and 0.8 * spread[0] < smoother_error / filter_error < 1.25 * spread[0]
    assert all(last_equal)
    low, high = chi2.ppf([0.0005, 0.9995], 6 * runs) / runs
    for name, values in (("filter", nees_filter), ("smoother", nees_smoother)):
        assert low < np.mean(values) < high, f"{name}: NEES mean {np.mean(values):.2f} outside [{low:.2f}, {high:.2f}]"


def test_a_pose_repeated_over_frames_is_one_measurement():
    # Each of 12 poses repeated over 8 frames, as the pipeline repeats a window's detection: taken
    # in once (measured), the track at those frames is the track of the 12 alone.
    rng = np.random.default_rng(4)
    covariance = np.diag([4e-4] * 3 + [1e-4] * 3)
    times = np.arange(96) / RATE
    rotations, positions = _walk(times[::8])
    rotations = rot.from_rotvec(rng.multivariate_normal(np.zeros(3), covariance[:3, :3], 12)) @ rotations
    positions = positions + rng.multivariate_normal(np.zeros(3), covariance[3:, 3:], 12)
    copies = batch_result(np.repeat(rotations, 8, axis=0), np.repeat(positions, 8, axis=0), covariance)
    first = np.arange(96) % 8 == 0
    once = track(times, copies, measured=first)
    alone = track(times[::8], batch_result(rotations, positions, covariance))
    assert (once.status[first] == "tracked").all() and (once.status[~first] == "predicted").all()
    np.testing.assert_allclose(once.poses.position[first], alone.poses.position, atol=1e-12)
    # Eight short predictions of a turning rotation compose to one long one to first order (the
    # left Jacobian's): the covariances agree to 1e-7 of 4e-4.
    np.testing.assert_allclose(once.covariances[first], alone.covariances, rtol=1e-4, atol=1e-7)
    # Every copy taken in, the covariance shrinks as if each brought news (to 0.59 of the trace
    # the last pose taken in once leaves; seeds 0-4: 0.584-0.587), and the walk looks like
    # stop-and-go: the first pose after each run of copies fails the gate (28-29 of 96 frames).
    # (Gaussian poses, pose_dof inf: the heavy tails would widen each run's first pose, which the
    # gate then takes.)
    every = track(times, copies, options=TrackerOptions(pose_dof=math.inf))
    assert np.trace(every.covariances[-1]) < 0.65 * np.trace(once.covariances[-8])
    assert (every.status == "rejected").sum() > 20
    with pytest.raises(ShapeError, match="measured"):
        track(times, copies, measured=first[1:])
    with pytest.raises(ShapeError, match="measured"):
        track(times, copies, measured=first.astype(int))


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3), st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))
def test_a_static_camera_stays_put_and_its_covariance_stays_positive_definite(rotvec, position):
    rotation, position = rot.from_rotvec(np.array(rotvec)), np.array(position)
    tracker = Tracker()
    for k in range(60):
        out = tracker.update(k / RATE, frame_result(rotation, position))
        eigenvalues = np.linalg.eigvalsh(tracker.state.hypotheses[0].motion.covariance)
        assert np.array_equal(
            tracker.state.hypotheses[0].motion.covariance, tracker.state.hypotheses[0].motion.covariance.T
        )
        assert eigenvalues.min() > 0
    assert np.abs(out.pose.position - position).max() < 1e-12
    assert rot.angle_between(out.pose.rotation, rotation) < 1e-12
    assert np.abs(out.velocity).max() < 1e-12


def _walk(times):
    return constant_velocity(
        times,
        rot.from_euler(np.pi, 0.1, 0.4),
        np.array([2.0, 2.0, 1.4]),
        np.array([0.0, 0.0, 0.5]),
        np.array([0.6, 0.0, 0.0]),
    )


def test_a_long_drop_out_predicts_then_recovers():
    times = np.arange(600) / RATE
    rotations, positions = _walk(times)
    status = np.where((times >= 5) & (times < 15), "degenerate", "ok")
    out = track(times, batch_result(rotations, positions, status=status))
    gone = (times >= 5) & (times < 15)
    # Predicted, then "lost" from the frame the position's standard deviation passes lost_sigma.
    spread = np.sqrt(np.linalg.eigvalsh(out.covariances[gone][:, 3:, 3:])[:, -1])
    np.testing.assert_array_equal(out.status[gone], np.where(spread > Tracker().lost_sigma, "lost", "predicted"))
    assert 0 < (out.status[gone] == "lost").sum() < gone.sum()
    assert (out.status[~gone] == "tracked").all()
    assert np.trace(out.covariances[np.flatnonzero(gone)[-1]]) > 100 * np.trace(out.covariances[10])
    back = np.flatnonzero(~gone & (times > 15))[5]
    assert np.linalg.norm(out.poses.position[back] - positions[back]) < 0.02


def test_an_outlier_frame_is_rejected():
    times = np.arange(120) / RATE
    rotations, positions = _walk(times)
    measured = positions.copy()
    measured[60] += (0.5, 0.0, 0.0)
    out = track(times, batch_result(rotations, measured))
    assert out.status[60] == "rejected"
    assert np.linalg.norm(out.poses.position[60] - positions[60]) < 1e-3
    assert (np.delete(out.status, 60) == "tracked").all()


def test_a_track_the_frames_contradict_gives_way_to_one_born_from_them():
    times = np.arange(120) / RATE
    rotations, positions = _walk(times)
    measured = positions.copy()
    measured[60:] += (2.0, 0.0, 0.0)  # the camera teleported (a wrong luminaire id, say)
    out = track(times, batch_result(rotations, measured))
    # The first pose beyond the gate is an outlier to the track; the next ones make the new line
    # born from it the likelier within a few frames, and the old one is dropped.
    assert out.status[60] == "rejected" and np.linalg.norm(out.poses.position[60] - positions[60]) < 0.01
    followed = int(np.argmax(np.linalg.norm(out.poses.position - measured, axis=1)[60:] < 0.05))
    assert 0 < followed <= 5 and (out.status[60 + followed :] != "rejected").all()
    assert np.linalg.norm(out.poses.position[-1] - measured[-1]) < 1e-3 and out.hypotheses[-1] == 1


def test_rejections_for_too_long_restart_the_filter():
    times = np.arange(120) / RATE
    rotations, positions = _walk(times)
    measured = positions.copy()
    measured[60:] += (2.0, 0.0, 0.0)
    # One hypothesis only: the line born from the poses loses the one place to the old track, and
    # the restart takes over.
    out = track(times, batch_result(rotations, measured), tracker=Tracker(restart_after=0.5, max_hypotheses=1))
    assert "restarted" in out.status
    assert (out.status[60 : np.flatnonzero(out.status == "restarted")[0]] == "rejected").all()
    assert np.linalg.norm(out.poses.position[-1] - measured[-1]) < 1e-3


def test_an_ambiguous_frame_is_resolved_by_the_motion():
    times = np.arange(90) / RATE
    rotations, positions = _walk(times)
    tracker = Tracker()
    for k in range(90):
        if k < 60:
            out = tracker.update(times[k], frame_result(rotations[k], positions[k]))
            continue
        # The other branch of the planar ambiguity: a pose turned 20 degrees, 50 cm away (wells
        # apart, beyond one_well_distance), given first.
        wrong = Pose(rot.from_rotvec((0.35, 0.0, 0.0)) @ rotations[k], positions[k] + (0.0, 0.5, 0.0))
        out = tracker.update(
            times[k],
            frame_result(
                wrong.rotation, wrong.position, status="ambiguous", alternative=Pose(rotations[k], positions[k])
            ),
        )
        assert out.status == "tracked" and out.hypotheses == 1
        assert np.linalg.norm(out.pose.position - positions[k]) < 1e-3


def test_an_ambiguous_start_keeps_both_until_the_motion_rules_one_out():
    times = np.arange(60) / RATE
    rotations, positions = _walk(times)
    rng = np.random.default_rng(0)
    tracker = Tracker()
    counts, first, second = [], [], []
    for k in range(60):
        # The wrong branch, 50 cm off (beyond one_well_distance), wanders a few centimetres frame to
        # frame: no constant velocity holds it.
        wrong = Pose(
            rot.from_rotvec((0.3, 0.0, 0.0)) @ rotations[k], positions[k] + (0.0, 0.5, 0.0) + rng.normal(0, 0.03, 3)
        )
        given_first = wrong if k % 2 else Pose(rotations[k], positions[k])
        other = Pose(rotations[k], positions[k]) if k % 2 else wrong
        out = tracker.update(
            times[k], frame_result(given_first.rotation, given_first.position, status="ambiguous", alternative=other)
        )
        counts.append(out.hypotheses)
        first.append(given_first)
        second.append(other)
    assert counts[0] == 2
    settled = int(np.argmax(np.array(counts) == 1))
    assert 0 < settled < 10
    assert all(c == 1 for c in counts[settled:])
    assert np.linalg.norm(out.pose.position - positions[-1]) < 1e-3
    # The smoother follows the surviving branch back to the first frame.
    smoothed = track(times, _ambiguous_results(first, second), smooth=True)
    assert np.linalg.norm(smoothed.poses.position - positions, axis=1).max() < 0.01
    # In hindsight the frames the filter found ambiguous took the surviving branch's pose.
    assert (smoothed.status == "tracked").all()
    assert (track(times, _ambiguous_results(first, second)).status[:settled] == "ambiguous").all()


def _ambiguous_results(first: list[Pose], second: list[Pose]) -> PoseResult:
    count = len(first)
    result = batch_result(
        np.stack([p.rotation for p in first]), np.stack([p.position for p in first]), status=["ambiguous"] * count
    )
    return PoseResult(
        result.pose,
        result.reprojection_rms,
        result.ok,
        result.status,
        "ml",
        result.points,
        result.covariance,
        Pose(np.stack([p.rotation for p in second]), np.stack([p.position for p in second])),
    )


def test_rotation_through_a_half_turn():
    # A yaw of 1 rad/s from 3 rad: the rotation vector passes angle pi and wraps round.
    times = np.arange(90) / RATE
    rotations, positions = constant_velocity(
        times, rot.rot_z(3.0) @ rot.rot_x(np.pi), np.zeros(3), np.array([0.0, 0.0, 1.0]), np.zeros(3)
    )
    out = track(times, batch_result(rotations, positions))
    assert (out.status == "tracked").all()
    assert rot.angle_between(out.poses.rotation, rotations).max() < 0.02
    assert rot.angle_between(out.poses.rotation[-1], rotations[-1]) < 1e-6


def test_frames_without_a_pose_before_the_first_wait():
    times = np.arange(5) / RATE
    rotations, positions = _walk(times)
    out = track(times, batch_result(rotations, positions, status=["degenerate", "uncertain", "ok", "ok", "ok"]))
    assert list(out.status) == ["waiting", "waiting", "tracked", "tracked", "tracked"]
    assert np.isnan(out.poses.position[:2]).all() and np.isfinite(out.poses.position[2:]).all()


def test_gyro_and_gravity_are_taken_in():
    # Poses only every 10th frame; the gyroscope carries the rotation in between.
    times = np.arange(120) / RATE
    rotations, positions = constant_velocity(
        times, rot.from_euler(0.2, 0.1, 0.3), np.zeros(3), np.array([0.3, -0.5, 0.8]), np.zeros(3)
    )
    status = np.where(np.arange(120) % 10 == 0, "ok", "degenerate")
    rates = np.einsum("tji,j->ti", rotations, (0.3, -0.5, 0.8))
    down = np.einsum("tji,j->ti", rotations, (0.0, 0.0, -1.0))
    with_imu = track(times, batch_result(rotations, positions, status=status), gyro=rates, gravity=3 * down)
    without = track(times, batch_result(rotations, positions, status=status))
    error_with = rot.angle_between(with_imu.poses.rotation, rotations)
    error_without = rot.angle_between(without.poses.rotation, rotations)
    assert error_with[20:].max() < 0.2 * error_without[20:].max()


def test_nees_and_pose_errors():
    truth = Pose(np.broadcast_to(np.eye(3), (2, 3, 3)), np.zeros((2, 3)))
    moved = Pose(np.stack([rot.rot_z(0.1), np.eye(3)]), np.array([[0.0, 0.0, 0.0], [0.0, 0.2, 0.0]]))
    np.testing.assert_allclose(pose_errors(moved, truth), [[0, 0, 0.1, 0, 0, 0], [0, 0, 0, 0, 0.2, 0]], atol=1e-15)
    np.testing.assert_allclose(nees(moved, np.broadcast_to(0.01 * np.eye(6), (2, 6, 6)), truth), [1.0, 4.0])
    assert chi_square_quantile_6(0.95) == pytest.approx(chi2.ppf(0.95, 6), rel=1e-9)


def test_exported():
    import importlib

    assert vlcpose.track is track and vlcpose.Tracker is Tracker
    assert vlcpose.Track is vlcpose.tracking.Track and vlcpose.TrackedPose is vlcpose.tracking.TrackedPose
    assert vlcpose.TrackerOptions is vlcpose.tracking.TrackerOptions and "TrackerOptions" in vlcpose.__all__
    # No module shadowed by the function: `vlcpose.track` is the function only.
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("vlcpose.track")


@pytest.mark.parametrize(
    "options, error, name",
    [
        ({"gate_probability": 1.5}, OptionError, "gate_probability"),
        ({"prune_ratio": 0}, NonFiniteError, "prune_ratio"),
        ({"acceleration_density": -1}, NonFiniteError, "acceleration_density"),
        ({"max_hypotheses": 0}, OptionError, "max_hypotheses"),
        ({"pose_covariance": np.eye(5)}, ShapeError, "pose_covariance"),
        ({"pose_covariance": -np.eye(6)}, OptionError, "pose_covariance"),
    ],
)
def test_bad_settings_raise_naming_them(options, error, name):
    with pytest.raises(error, match=name):
        Tracker(**options)


def test_bad_updates_raise_naming_the_argument():
    tracker = Tracker()
    tracker.update(1.0, frame_result(np.eye(3), np.zeros(3)))
    with pytest.raises(OptionError, match="time"):
        tracker.update(0.5, None)
    with pytest.raises(NonFiniteError, match="time"):
        tracker.update(np.nan, None)
    with pytest.raises(ShapeError, match="gyro"):
        tracker.update(2.0, None, gyro=np.zeros(2))
    with pytest.raises(OptionError, match="gravity"):
        tracker.update(2.0, None, gravity=np.zeros(3))
    with pytest.raises(OptionError, match="result"):
        tracker.update(2.0, "a pose")
    with pytest.raises(OptionError, match="pose_covariance"):
        tracker.update(2.0, frame_result(np.eye(3), np.zeros(3), covariance=None))


def test_bad_sequences_raise_naming_the_argument():
    times = np.arange(3) / RATE
    rotations, positions = _walk(times)
    result = batch_result(rotations, positions)
    with pytest.raises(ShapeError, match="results"):
        track(np.arange(4) / RATE, result)
    with pytest.raises(OptionError, match="times"):
        track(times[::-1], result)
    with pytest.raises(ShapeError, match="gyro"):
        track(times, result, gyro=np.zeros((2, 3)))
    with pytest.raises(OptionError, match="results"):
        track(times, frame_result(np.eye(3), np.zeros(3)))


def test_pose_files_carry_the_filtered_columns(tmp_path):
    import csv
    import json

    from vlcpose.io import pose_rows, write_poses
    from vlcpose.locating.located import Located

    times = np.arange(10) / RATE
    rotations, positions = _walk(times)
    result = batch_result(rotations, positions)
    tracked = track(times, result)
    located = Located.of_poses(np.arange(10), times, result, vlcpose.sim.tracking_luminaire(), 7)
    rows = pose_rows(located, tracked)
    assert rows[0]["x_m"] == positions[0, 0] and rows[-1]["filtered_status"] == "tracked"
    assert rows[-1]["filtered_x_m"] == pytest.approx(tracked.poses.position[-1, 0])
    assert abs(rows[-1]["filtered_x_m"] - positions[-1, 0]) < 1e-4
    write_poses(located, tmp_path / "poses.csv", tracked)
    with open(tmp_path / "poses.csv", newline="") as handle:
        last = list(csv.DictReader(handle))[-1]
    np.testing.assert_allclose(json.loads(last["filtered_covariance_rad_m"]), tracked.covariances[-1])
    np.testing.assert_allclose(json.loads(last["filtered_ros_covariance_m_rad"])[0][0], tracked.covariances[-1, 3, 3])


def test_locate_refuses_smooth_without_track(capsys):
    from vlcpose.cli import main

    with pytest.raises(SystemExit):
        main(["locate", "c.npz", "--smooth"])
    assert "--smooth: only with --track" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["locate", "c.npz", "--track", "--method", "vp4l"])
    assert "--track: needs the poses' covariances" in capsys.readouterr().err


def test_a_kept_state_resumes():
    from dataclasses import replace

    times = np.arange(20) / RATE
    rotations, positions = _walk(times)
    tracker = Tracker()
    for k in range(10):
        tracker.update(times[k], frame_result(rotations[k], positions[k] + 0.001 * k))
    resumed = replace(tracker, state=tracker.state)
    for k in range(10, 20):
        first = tracker.update(times[k], frame_result(rotations[k], positions[k]))
        again = resumed.update(times[k], frame_result(rotations[k], positions[k]))
    np.testing.assert_array_equal(first.pose.position, again.pose.position)
    np.testing.assert_array_equal(first.covariance, again.covariance)


def _rows(path) -> list[dict]:
    import csv

    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _positions(rows, prefix="") -> np.ndarray:
    return np.array([[float(row[f"{prefix}{axis}_m"]) for axis in "xyz"] for row in rows])


def _position_variances(rows, column) -> np.ndarray:
    import json

    return np.array([np.diag(json.loads(row[column]))[3:] for row in rows])


@pytest.mark.slow
def test_locate_track_takes_the_key_frame_of_a_region_of_interest_capture_in_once(tmp_path, capsys):
    from vlcpose.cli import main

    capture = tmp_path / "cap.npz"
    assert main(["render", "--out", str(capture), "--quiet"]) == 0
    assert main(["locate", str(capture), "--quiet", "--track", "--out", str(tmp_path / "f.csv")]) == 0
    assert main(["locate", str(capture), "--quiet", "--track", "--smooth", "--out", str(tmp_path / "s.csv")]) == 0
    said, progress = capsys.readouterr()
    assert progress == ""  # --quiet: neither rendering, writing, reading nor finding says a word
    filtered, smoothed = _rows(tmp_path / "f.csv"), _rows(tmp_path / "s.csv")
    # Every pose is solved from the one key frame: one measurement, however many frames repeat
    # it. The filter starts from it and then only predicts; its covariance never drops below
    # the frame's (taking each of the ~2100 copies in shrank it 3.2 times, to 0.88 mm from 2.86),
    # and once its position spread passes lost_sigma the track says it is lost.
    statuses = [row["filtered_status"] for row in filtered]
    predicted = statuses.count("predicted")
    lost = len(statuses) - 1 - predicted
    assert 0 < predicted and statuses == ["tracked"] + ["predicted"] * predicted + ["lost"] * lost
    np.testing.assert_array_equal(_positions(filtered, "filtered_"), _positions(filtered))
    frame = _position_variances(filtered, "covariance_rad_m")
    kept = _position_variances(filtered, "filtered_covariance_rad_m")
    np.testing.assert_allclose(kept[0], frame[0], rtol=1e-9)
    assert (kept[1:] > frame[1:]).all() and (np.diff(kept, axis=0) > 0).all()
    # Nothing later to learn: the smoother gives the filter's estimates back.
    np.testing.assert_allclose(_positions(smoothed, "filtered_"), _positions(filtered, "filtered_"), atol=1e-12)
    np.testing.assert_allclose(_position_variances(smoothed, "filtered_covariance_rad_m"), kept, rtol=1e-9)
    assert "filtered_ros_covariance_m_rad" in filtered[0]
    assert "filtered from 1 detection(s)" in said and "smoothed from 1 detection(s)" in said


@pytest.mark.slow
def test_locate_track_and_smooth_differ_from_the_frames_as_their_covariances_say(small_capture_file, tmp_path, capsys):
    from vlcpose.cli import main
    from vlcpose.io import load_capture
    from vlcpose.locating.frames import locate

    # The corners' noise of this capture is about 0.02 px: at that sigma the frames' position
    # NEES is 2.9, for 3 degrees of freedom (seeds 2-6: 2.5-2.9).
    options = ["--quiet", "--sigma-px", "0.02", "--track"]
    assert main(["locate", str(small_capture_file), *options, "--out", str(tmp_path / "f.csv")]) == 0
    assert main(["locate", str(small_capture_file), *options, "--smooth", "--out", str(tmp_path / "s.csv")]) == 0
    said = capsys.readouterr().out
    # The first located frame of each window (seed 2's transmitter is decoded 19 windows before the end).
    first = np.unique(locate(load_capture(small_capture_file), sigma_px=0.02).frame_indices // 16).size
    filtered_rows, smoothed_rows = _rows(tmp_path / "f.csv"), _rows(tmp_path / "s.csv")
    # Each window of 16 frames is one detection: taken in once, the frames between only predict.
    assert sum(row["filtered_status"] == "tracked" for row in filtered_rows) == first == 19
    assert {row["filtered_status"] for row in filtered_rows} == {"tracked", "predicted"}
    frames, filtered = _positions(filtered_rows), _positions(filtered_rows, "filtered_")
    smoothed = _positions(smoothed_rows, "filtered_")
    # Seed 2 (seeds 2-6 in brackets): the filter moves off the frames' poses by up to 29 mm
    # (7-29) and the smoother off the filter's by 34 mm (13-34).
    assert np.abs(filtered - frames).max() > 3e-3 and np.abs(smoothed - filtered).max() > 3e-3
    filter_variance = _position_variances(filtered_rows, "filtered_covariance_rad_m")
    smoother_variance = _position_variances(smoothed_rows, "filtered_covariance_rad_m")
    assert (smoother_variance <= filter_variance * (1 + 1e-9)).all()
    np.testing.assert_allclose(smoother_variance[-1], filter_variance[-1], rtol=1e-9)
    # Errors as the covariances say: the smoother's RMS error is 0.64 of the frames' (seeds 2-6:
    # 0.62-0.65; the bound 10 % above). A still camera under the hand-held model's motion noise:
    # both covariances are pessimistic, position NEES 1.5 and 2.4 (1.4-1.9, 2.2-2.8) for 3
    # degrees of freedom, not the 13 and 25 (12-16, 25-33) that taking each window's pose in 16
    # times gave, nor its ratio of 0.72 (0.72-0.79).
    assert _rms(smoothed) < 0.71 * _rms(frames)
    assert _position_nees(filtered_rows, filtered) < 3
    assert _position_nees(smoothed_rows, smoothed) < 3
    assert "filtered from 19 detection(s)" in said and "smoothed from 19 detection(s)" in said


def _rms(positions) -> float:
    return float(np.sqrt(np.mean(np.sum((positions - SMALL_POSITION) ** 2, axis=1))))


def _position_nees(rows, positions) -> float:
    """The mean over frames of the position's NEES (3 degrees of freedom) at the filtered_
    covariance."""
    import json

    errors = positions - SMALL_POSITION
    variances = np.array([np.array(json.loads(row["filtered_covariance_rad_m"]))[3:, 3:] for row in rows])
    return float(np.mean(np.einsum("ni,ni->n", errors, np.linalg.solve(variances, errors[..., None])[..., 0])))


def test_a_waiting_frame_is_nan_and_the_start_takes_the_initial_spreads():
    tracker = Tracker(initial_velocity_sigma=0.5, initial_angular_velocity_sigma=0.25)
    waiting = tracker.update(0.0, None)
    assert waiting.status == "waiting" and waiting.hypotheses == 0
    assert waiting.pose.rotation.shape == (3, 3) and np.isnan(waiting.pose.rotation).all()
    assert waiting.pose.position.shape == (3,) and np.isnan(waiting.pose.position).all()
    assert waiting.covariance.shape == (6, 6) and np.isnan(waiting.covariance).all()
    assert np.isnan(waiting.velocity).all() and np.isnan(waiting.angular_velocity).all()
    started = tracker.update(0.1, frame_result(np.eye(3), np.ones(3)))
    assert started.status == "tracked" and started.hypotheses == 1
    full = tracker.state.hypotheses[0].motion.covariance
    np.testing.assert_array_equal(full[:6, :6], POSE_COVARIANCE)
    np.testing.assert_array_equal(full[6:9, 6:9], 0.25**2 * np.eye(3))
    np.testing.assert_array_equal(full[9:, 9:], 0.5**2 * np.eye(3))
    # Two frames at the same time are allowed (a time must not go back, it may stay).
    assert tracker.update(0.1, frame_result(np.eye(3), np.ones(3))).status == "tracked"


def test_a_result_without_covariance_takes_the_trackers_pose_covariance():
    times = np.arange(5) / RATE
    rotations, positions = _walk(times)
    bare = batch_result(rotations, positions)
    bare = PoseResult(
        bare.pose, bare.reprojection_rms, bare.ok, bare.status, "vp4l", bare.points, None, bare.alternative
    )
    with pytest.raises(OptionError, match="give the Tracker a pose_covariance"):
        track(times, bare)
    given = track(times, bare, tracker=Tracker(pose_covariance=4 * POSE_COVARIANCE))
    assert (given.status == "tracked").all()
    np.testing.assert_array_equal(given.covariances[0], 4 * POSE_COVARIANCE)
    with pytest.raises(OptionError, match="pose_covariance must be symmetric positive definite"):
        Tracker(pose_covariance=np.diag([1.0, 1, 1, 1, 1, 0]))


def test_gravity_alone_corrects_the_tilt_and_weighs_the_hypotheses():
    # Poses every 10th frame, turned 2 degrees off the truth about X; gravity read every frame.
    times = np.arange(60) / RATE
    rotations, positions = constant_velocity(
        times, rot.from_euler(0.2, 0.1, 0.3), np.zeros(3), np.zeros(3), np.zeros(3)
    )
    status = np.where(np.arange(60) % 10 == 0, "ok", "degenerate")
    tilted = rot.from_rotvec((np.radians(2.0), 0.0, 0.0)) @ rotations
    down = np.einsum("tji,j->ti", rotations, (0.0, 0.0, -1.0))
    with_gravity = track(times, batch_result(tilted, positions, status=status), gravity=down)
    without = track(times, batch_result(tilted, positions, status=status))
    assert rot.angle_between(without.poses.rotation[-1], rotations[-1]) > np.radians(1.9)
    assert rot.angle_between(with_gravity.poses.rotation[-1], rotations[-1]) < np.radians(0.5)
    # An ambiguous start whose two poses differ in tilt: gravity, read with the first frame,
    # picks the true one, whichever the result gives first.
    tracker = Tracker()
    wrong = Pose(rot.from_rotvec((0.35, 0.0, 0.0)) @ rotations[0], positions[0] + (0.0, 0.5, 0.0))
    out = tracker.update(
        0.0,
        frame_result(wrong.rotation, wrong.position, status="ambiguous", alternative=Pose(rotations[0], positions[0])),
        gravity=down[0],
    )
    assert out.hypotheses == 1 and rot.angle_between(out.pose.rotation, rotations[0]) < 1e-9


def test_bad_readings_are_named_exactly():
    times = np.arange(3) / RATE
    rotations, positions = _walk(times)
    result = batch_result(rotations, positions)
    with pytest.raises(ShapeError, match=r"^gyro must be a numeric array, got str$"):
        track(times, result, gyro="spin")
    with pytest.raises(ShapeError, match=r"^gravity must have shape \(3, 3\) for 3 frames, got \(3, 2\)$"):
        track(times, result, gravity=np.zeros((3, 2)))
    tracker = Tracker()
    with pytest.raises(ShapeError, match=r"^gyro must have shape \(3,\), got \(2,\)$"):
        tracker.update(0.0, None, gyro=np.zeros(2))
    with pytest.raises(ShapeError, match=r"^gravity must be a numeric array, got str$"):
        tracker.update(0.0, None, gravity="down")


def test_one_gravity_reading_sets_the_tilt_variance_to_its_own():
    # A rotation known to 0.1 rad, one gravity reading to 1 mrad: the tilt about the world's X
    # and Y becomes the reading's (the posterior of 1e-2 and 1e-6 is 1e-6 to 1e-4), the turn
    # about the vertical stays as it was.
    rotation = rot.from_euler(0.2, -0.1, 0.7)
    covariance = np.diag([1e-2] * 3 + [1e-4] * 3)
    tracker = Tracker(gravity_sigma=1e-3)
    tracker.update(
        0.0, frame_result(rotation, np.zeros(3), covariance=covariance), gravity=rotation.T @ (0.0, 0.0, -1.0)
    )
    tilt = tracker.state.hypotheses[0].motion.covariance[:3, :3]
    expected = 1 / (1 / 1e-2 + 1 / 1e-6)
    np.testing.assert_allclose(np.diag(tilt)[:2], expected, rtol=1e-6)
    np.testing.assert_allclose(tilt[2, 2], 1e-2, rtol=1e-6)


def test_the_rotation_jacobian_is_the_left_jacobian_of_so3():
    from vlcpose.tracking.model import _rotation_jacobian

    rng = np.random.default_rng(9)
    for angle in (1e-8, 0.3, 1.0, 2.5):
        turn = angle * rng.normal(size=3) / np.linalg.norm(rng.normal(size=3))
        step = 1e-6 * rng.normal(size=3)
        moved = rot.from_rotvec(turn + step) @ rot.from_rotvec(turn).T
        np.testing.assert_allclose(rot.to_rotvec(moved), _rotation_jacobian(turn) @ step, rtol=0, atol=1e-11)


def test_the_trackers_pose_covariance_is_kept_as_checked():
    tracker = Tracker(pose_covariance=POSE_COVARIANCE.tolist())
    assert isinstance(tracker.pose_covariance, np.ndarray) and tracker.pose_covariance.dtype == np.float64
    np.testing.assert_array_equal(tracker.pose_covariance, POSE_COVARIANCE)


def test_reset_forgets_and_located_without_detections_measures_every_frame():
    from vlcpose.locating.located import Located

    tracker = Tracker()
    tracker.update(0.0, frame_result(np.eye(3), np.zeros(3)))
    tracker.reset()
    assert tracker.state.hypotheses == () and tracker.update(5.0, None).status == "waiting"
    result = batch_result(np.broadcast_to(np.eye(3), (3, 3, 3)), np.zeros((3, 3)))
    located = Located.of_poses(np.arange(3), np.arange(3) / RATE, result, vlcpose.sim.tracking_luminaire(), 7)
    assert located.measured.tolist() == [True, True, True]
    repeated = Located.of_poses(
        np.arange(3), np.arange(3) / RATE, result, vlcpose.sim.tracking_luminaire(), 7, detections=np.array([4, 4, 5])
    )
    assert repeated.measured.tolist() == [True, False, True]
