"""Simulated motion: seeded, the stated speeds and IMU figures, drop-outs, and tracked end to end."""

import math

import numpy as np
import pytest

import vlcpose
from vlcpose.errors import OptionError
from vlcpose.model import rotation as rot
from vlcpose.sim import Imu, record, solve_recording
from vlcpose.tracking import nees, track


@pytest.fixture(scope="module")
def walk():
    return record("walking", 30.0, 30.0, seed=4, dropouts=((10.0, 15.0),))


def test_a_seed_gives_the_same_recording():
    first, again = record("robot", 2.0, seed=3), record("robot", 2.0, seed=3)
    np.testing.assert_array_equal(first.pixels, again.pixels)
    np.testing.assert_array_equal(first.gyro, again.gyro)
    assert not np.array_equal(first.pixels, record("robot", 2.0, seed=4).pixels)


@pytest.mark.parametrize("kind, low, high", [("walking", 0.5, 1.5), ("robot", 0.5, 0.8)])
def test_speeds_are_as_stated(kind, low, high):
    recording = record(kind, 60.0, 100.0, seed=1)
    # The path's own speed: the hand's sway and the steps' bob (walking) add a few cm/s.
    speed = np.linalg.norm(np.diff(recording.poses.position[:, :2], axis=0), axis=1) * 100.0
    assert low - 0.1 < np.percentile(speed, 5) and np.percentile(speed, 95) < high + 0.1
    assert np.median(speed) == pytest.approx((low + high) / 2, abs=0.15)


def test_a_robot_is_planar_and_looks_up():
    recording = record("robot", 10.0, seed=2)
    assert np.ptp(recording.poses.position[:, 2]) == 0
    np.testing.assert_allclose(recording.poses.rotation[:, :, 2], np.broadcast_to((0, 0, 1.0), (300, 3)), atol=1e-12)
    # Its yaw rate, about the optical axis, is the only angular velocity.
    np.testing.assert_allclose(recording.angular_velocity[:, :2], 0, atol=1e-6)
    assert np.abs(recording.angular_velocity[:, 2]).max() > 0.5


def test_the_true_angular_velocity_turns_one_frame_into_the_next():
    recording = record("walking", 5.0, 1500.0, seed=5)
    step = rot.to_rotvec(np.swapaxes(recording.poses.rotation[:-1], -1, -2) @ recording.poses.rotation[1:]) * 1500
    np.testing.assert_allclose(
        step, 0.5 * (recording.angular_velocity[:-1] + recording.angular_velocity[1:]), atol=1e-3
    )


def test_the_imu_has_the_stated_noise():
    imu = Imu(gyro_bias_sigma=0.0, gyro_bias_walk=1e-12)
    recording = record("walking", 100.0, 30.0, seed=6, imu=imu)
    noise = recording.gyro - recording.angular_velocity
    assert noise.std() == pytest.approx(0.005 * math.sqrt(30.0), rel=0.05)
    down = np.einsum("tji,j->ti", recording.poses.rotation, (0.0, 0.0, -1.0))
    angle = np.arccos(np.clip(np.sum(recording.gravity * down, axis=1), -1, 1))
    # Two axes of 1 degree across the direction: a Rayleigh law, RMS sqrt(2) degrees.
    assert np.degrees(np.sqrt(np.mean(angle**2))) == pytest.approx(math.sqrt(2), rel=0.05)
    biased = record("walking", 100.0, 30.0, seed=6)
    assert np.abs((biased.gyro - biased.angular_velocity).mean(axis=0)).max() > 1e-3


def test_pixels_are_the_projection_and_drop_outs_are_empty(walk):
    clean = record("walking", 30.0, 30.0, seed=4, sigma_px=0.0, dropouts=((10.0, 15.0),))
    seen = clean.visible
    assert not seen[(clean.times >= 10) & (clean.times < 15)].any() and seen.mean() > 0.8
    assert np.isnan(clean.pixels[~seen]).all()
    k = np.flatnonzero(seen)[0]
    projected = clean.camera.project(clean.poses[k].world_to_camera(clean.luminaire.vertices_world))
    np.testing.assert_allclose(clean.pixels[k], projected)
    assert np.nanstd(walk.pixels - clean.pixels) == pytest.approx(0.5, rel=0.05)


def test_bad_options_raise_naming_them():
    for kwargs, name in (
        ({"kind": "bicycle"}, "kind"),
        ({"kind": "robot", "seconds": 0}, "seconds"),
        ({"kind": "robot", "rate": -30}, "rate"),
        ({"kind": "robot", "sigma_px": -1}, "sigma_px"),
        ({"kind": "robot", "speed": (1.0, 0.5)}, "speed"),
    ):
        with pytest.raises(OptionError, match=name):
            record(**kwargs)


def test_a_walk_is_tracked_through_its_drop_out(walk):
    result = solve_recording(walk)
    assert len(result) == len(walk) and (result.status[~walk.visible] == "degenerate").all()
    out = track(walk.times, result, gyro=walk.gyro, gravity=walk.gravity)
    truth = walk.poses
    frame_error = np.linalg.norm(result.pose.position - truth.position, axis=1)[result.ok]
    error = np.linalg.norm(out.poses.position - truth.position, axis=1)
    # Seed 4, against seeds 4-13 in brackets. One recording's frames are correlated, so seeds
    # scatter by about the 10 % a regression would make; each bound is seed 4's figure moved by
    # 9-10 %, which a 10 % regression crosses.
    # The track's RMS error: 0.353 of the frames' (0.323-0.390).
    frame_rms = np.sqrt(np.mean(frame_error**2))
    assert np.sqrt(np.mean(error[result.ok] ** 2)) < 0.385 * frame_rms
    assert np.isin(out.status[~walk.visible], ("predicted", "lost")).all()
    # Within a second of the drop-out's end the error is back below the per-frame RMS: the worst
    # 0.80 of it (0.70-0.97).
    back = (walk.times >= 16.0) & result.ok
    assert error[back].max() < 0.88 * frame_rms
    # NEES 5.58 (4.75-5.65) for 6 degrees of freedom.
    scores = nees(out.poses, out.covariances, truth)
    assert 5.1 < np.nanmean(scores) < 6.1, f"seed 4: NEES mean {np.nanmean(scores):.2f}"


def test_a_single_frame_result_updates_a_tracker(walk):
    k = np.flatnonzero(walk.visible)[0]
    result = vlcpose.solve(walk.pixels[k], walk.camera, walk.luminaire, sigma_px=walk.sigma_px)
    tracker = vlcpose.Tracker()
    estimate = tracker.update(walk.times[k], result, gyro=walk.gyro[k], gravity=walk.gravity[k])
    assert estimate.status == "tracked" and np.linalg.norm(estimate.pose.position - walk.poses.position[k]) < 0.05
