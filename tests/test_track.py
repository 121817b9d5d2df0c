"""The tracker: exact on noise-free constant-velocity motion, the smoother against batch least
squares, consistency (NEES), its invariants, drop-outs, outliers, ambiguity, wrap-around, bad input."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

import vlcpose
from vlcpose import Pose, PoseResult
from vlcpose import rotation as rot
from vlcpose.errors import NonFiniteError, OptionError, ShapeError
from vlcpose.track import Tracker, chi_square_quantile_6, nees, pose_errors, track

RATE = 30.0
POSE_COVARIANCE = np.diag([1e-4] * 3 + [1e-4] * 3)


def frame_result(rotation, position, covariance=POSE_COVARIANCE, status="ok", alternative=None) -> PoseResult:
    """One frame's result as `solve` gives it."""
    return PoseResult(Pose(rotation, position), 0.0, status == "ok", status, "ml", np.zeros((4, 2)), covariance,
                      alternative)


def batch_result(rotations, positions, covariance=POSE_COVARIANCE, status=None) -> PoseResult:
    count = positions.shape[0]
    status = np.full(count, "ok", dtype="<U16") if status is None else np.asarray(status, dtype="<U16")
    return PoseResult(Pose(rotations, positions), np.zeros(count), status == "ok", status, "ml",
                      np.zeros((count, 4, 2)), np.broadcast_to(covariance, (count, 6, 6)).copy(),
                      Pose(np.full((count, 3, 3), np.nan), np.full((count, 3), np.nan)))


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
        row[:, 6 * k: 6 * k + 3] = np.eye(3)
        add(row, measured[k], np.linalg.inv(covariance))
    row = np.zeros((3, 6 * count))
    row[:, 3:6] = np.eye(3)
    add(row, np.zeros(3), np.eye(3) / tracker.initial_velocity_sigma**2)
    for k in range(count - 1):
        dt = times[k + 1] - times[k]
        q = tracker.acceleration_density
        noise = np.block([[q * dt**3 / 3 * np.eye(3), q * dt**2 / 2 * np.eye(3)],
                          [q * dt**2 / 2 * np.eye(3), q * dt * np.eye(3)]])
        row = np.zeros((6, 6 * count))
        transition = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
        row[:, 6 * (k + 1): 6 * (k + 2)] = np.eye(6)
        row[:, 6 * k: 6 * (k + 1)] = -transition
        add(row, np.zeros(6), np.linalg.inv(noise))
    a = np.concatenate(rows)
    b = np.concatenate(targets)
    information = np.zeros((a.shape[0], a.shape[0]))
    start = 0
    for w in weights:
        information[start: start + w.shape[0], start: start + w.shape[0]] = w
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
    out = track(times, batch_result(np.broadcast_to(np.eye(3), (25, 3, 3)), positions, covariance), smooth=True,
                tracker=tracker)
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


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3), st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))
def test_a_static_camera_stays_put_and_its_covariance_stays_positive_definite(rotvec, position):
    rotation, position = rot.from_rotvec(np.array(rotvec)), np.array(position)
    tracker = Tracker()
    for k in range(60):
        out = tracker.update(k / RATE, frame_result(rotation, position))
        eigenvalues = np.linalg.eigvalsh(tracker.state.hypotheses[0].motion.covariance)
        assert np.array_equal(tracker.state.hypotheses[0].motion.covariance,
                              tracker.state.hypotheses[0].motion.covariance.T)
        assert eigenvalues.min() > 0
    assert np.abs(out.pose.position - position).max() < 1e-12
    assert rot.angle_between(out.pose.rotation, rotation) < 1e-12
    assert np.abs(out.velocity).max() < 1e-12


def _walk(times):
    return constant_velocity(times, rot.from_euler(np.pi, 0.1, 0.4), np.array([2.0, 2.0, 1.4]),
                             np.array([0.0, 0.0, 0.5]), np.array([0.6, 0.0, 0.0]))


def test_a_long_drop_out_predicts_then_recovers():
    times = np.arange(600) / RATE
    rotations, positions = _walk(times)
    status = np.where((times >= 5) & (times < 15), "degenerate", "ok")
    out = track(times, batch_result(rotations, positions, status=status))
    gone = (times >= 5) & (times < 15)
    assert (out.status[gone] == "predicted").all()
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


def test_rejections_for_too_long_restart_the_filter():
    times = np.arange(120) / RATE
    rotations, positions = _walk(times)
    measured = positions.copy()
    measured[60:] += (2.0, 0.0, 0.0)  # the camera teleported (a wrong luminaire id, say)
    out = track(times, batch_result(rotations, measured), tracker=Tracker(restart_after=0.5))
    assert "restarted" in out.status
    assert np.linalg.norm(out.poses.position[-1] - measured[-1]) < 1e-3


def test_an_ambiguous_frame_is_resolved_by_the_motion():
    times = np.arange(90) / RATE
    rotations, positions = _walk(times)
    tracker = Tracker()
    for k in range(90):
        if k < 60:
            out = tracker.update(times[k], frame_result(rotations[k], positions[k]))
            continue
        # The other branch of the planar ambiguity: a pose turned 20 degrees, 15 cm away, given first.
        wrong = Pose(rot.from_rotvec((0.35, 0.0, 0.0)) @ rotations[k], positions[k] + (0.0, 0.15, 0.0))
        out = tracker.update(times[k], frame_result(wrong.rotation, wrong.position, status="ambiguous",
                                                    alternative=Pose(rotations[k], positions[k])))
        assert out.status == "tracked" and out.hypotheses == 1
        assert np.linalg.norm(out.pose.position - positions[k]) < 1e-3


def test_an_ambiguous_start_keeps_both_until_the_motion_rules_one_out():
    times = np.arange(60) / RATE
    rotations, positions = _walk(times)
    rng = np.random.default_rng(0)
    tracker = Tracker()
    counts, first, second = [], [], []
    for k in range(60):
        # The wrong branch wanders a few centimetres frame to frame: no constant velocity holds it.
        wrong = Pose(rot.from_rotvec((0.3, 0.0, 0.0)) @ rotations[k], positions[k] + (0.0, 0.2, 0.0)
                     + rng.normal(0, 0.03, 3))
        given_first = wrong if k % 2 else Pose(rotations[k], positions[k])
        other = Pose(rotations[k], positions[k]) if k % 2 else wrong
        out = tracker.update(times[k], frame_result(given_first.rotation, given_first.position, status="ambiguous",
                                                    alternative=other))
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
    assert (smoothed.status[:settled] == "ambiguous").all()


def _ambiguous_results(first: list[Pose], second: list[Pose]) -> PoseResult:
    count = len(first)
    result = batch_result(np.stack([p.rotation for p in first]), np.stack([p.position for p in first]),
                          status=["ambiguous"] * count)
    return PoseResult(result.pose, result.reprojection_rms, result.ok, result.status, "ml", result.points,
                      result.covariance, Pose(np.stack([p.rotation for p in second]),
                                              np.stack([p.position for p in second])))


def test_rotation_through_a_half_turn():
    # A yaw of 1 rad/s from 3 rad: the rotation vector passes angle pi and wraps round.
    times = np.arange(90) / RATE
    rotations, positions = constant_velocity(times, rot.rot_z(3.0) @ rot.rot_x(np.pi), np.zeros(3),
                                             np.array([0.0, 0.0, 1.0]), np.zeros(3))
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
    rotations, positions = constant_velocity(times, rot.from_euler(0.2, 0.1, 0.3), np.zeros(3),
                                             np.array([0.3, -0.5, 0.8]), np.zeros(3))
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
    assert vlcpose.track is track and vlcpose.Tracker is Tracker


@pytest.mark.parametrize("options, error, name", [
    ({"gate_probability": 1.5}, OptionError, "gate_probability"),
    ({"prune_ratio": 0}, NonFiniteError, "prune_ratio"),
    ({"acceleration_density": -1}, NonFiniteError, "acceleration_density"),
    ({"max_hypotheses": 0}, OptionError, "max_hypotheses"),
    ({"pose_covariance": np.eye(5)}, ShapeError, "pose_covariance"),
    ({"pose_covariance": -np.eye(6)}, OptionError, "pose_covariance"),
])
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
    from vlcpose.pipeline import Located

    times = np.arange(10) / RATE
    rotations, positions = _walk(times)
    result = batch_result(rotations, positions)
    tracked = track(times, result)
    located = Located(np.arange(10), times, result, vlcpose.sim.tracking_luminaire(), 7, [], result.points, "leds",
                      np.zeros(10))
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


def test_locate_track_writes_the_filtered_columns(tmp_path, capsys):
    import csv

    from vlcpose.cli import main

    capture, poses = tmp_path / "cap.npz", tmp_path / "poses.csv"
    assert main(["render", "--out", str(capture), "--quiet"]) == 0
    assert main(["locate", str(capture), "--quiet", "--sigma-px", "0.05", "--track", "--smooth",
                 "--out", str(poses)]) == 0
    assert "smoothed: last position" in capsys.readouterr().out
    with open(poses, newline="") as handle:
        rows = list(csv.DictReader(handle))
    # The camera holds still: the smoothed pose agrees with every frame's to well under a millimetre.
    assert {row["filtered_status"] for row in rows} == {"tracked"}
    spread = [abs(float(row["filtered_x_m"]) - float(row["x_m"])) for row in rows]
    assert max(spread) < 1e-3 and "filtered_ros_covariance_m_rad" in rows[0]
