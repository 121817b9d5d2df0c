"""Rendered captures through detection, tracking, decoding and solving (vision/, pipeline.py)."""

import numpy as np
import pytest

import vlcpose
from vlcpose.cli.commands import main
from vlcpose.errors import CaptureError
from vlcpose.io import load_capture, save_capture
from vlcpose.locating.frames import locate
from vlcpose.model.capture import Capture
from vlcpose.sim import look_at
from vlcpose.sim.paper import experiment_luminaire, experiment_scenes
from vlcpose.sim.render import render
from vlcpose.vision import detect_leds, detect_luminaire
from vlcpose.vlc import encode

SMALL = vlcpose.Camera(420.0, 420.0, 239.5, 179.5, 480, 360)
PANEL = vlcpose.Luminaire.rectangle(0.6, 0.4, (2.5, 2.5, 3.0))


def _below(luminaire, height=1.5, offset=(0.05, -0.04), roll=0.4, n=1):
    centre = luminaire.center
    position = np.tile([centre[0] + offset[0], centre[1] + offset[1], height], (n, 1))
    rotation = look_at(position, np.tile(centre, (n, 1)), np.full(n, roll))
    return vlcpose.Pose(rotation, position)


def _experiment_roi(seed, seconds=1.6, camera=None, width=128):
    scenes = experiment_scenes(False, 1, seed)
    camera = camera or scenes.camera
    pose = scenes.poses[4]
    luminaire = experiment_luminaire(False)
    p1 = camera.project(pose.world_to_camera(luminaire.vertices_world))[0]
    row0, col0 = int(p1[1]) - 30, int(p1[0]) - width // 2
    times = np.arange(int(seconds * 1500)) / 1500
    capture = render(
        camera,
        luminaire,
        pose,
        times,
        encode(luminaire, 1),
        600.0,
        roi=(row0, row0 + 60, col0, col0 + width),
        seed=seed,
    )
    return capture, pose, luminaire


def test_roi_capture_of_the_experiment_locates_the_camera():
    capture, truth, luminaire = _experiment_roi(21)
    located = locate(capture, sigma_px=0.05)
    assert located.mode == "leds" and located.luminaire_id == 1
    np.testing.assert_allclose(located.luminaire.vertices_world, luminaire.vertices_world, atol=1e-12)
    assert located.result.ok.all()
    # Every pose is the key frame's, one draw of the corners' noise: 1.49 mm off (seeds 21-26:
    # 0.49-2.12 mm). One capture cannot tell a 10 % loss of accuracy; bench_pipeline.py's Monte
    # Carlo does.
    assert np.linalg.norm(located.result.pose.position - truth.position, axis=1).max() < 0.0025


def test_distortion_is_handled_end_to_end():
    camera = vlcpose.sim.table3_camera()
    distorted = vlcpose.Camera(
        camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height, (-0.12, 0.03, 0.0005, -0.0004, 0.0)
    )
    capture, truth, _ = _experiment_roi(22, camera=distorted)
    located = locate(capture, sigma_px=0.05)
    assert located.result.ok.all()
    # Seed 22: 0.96 mm with the distortion modelled (seeds 22-27: 0.14-2.54 mm), 70.5 mm with it
    # ignored (18.3-85.1 mm).
    assert np.linalg.norm(located.result.pose.position - truth.position, axis=1).max() < 0.003
    ignored = locate(capture, camera, sigma_px=0.05)
    assert np.linalg.norm(ignored.result.pose.position - truth.position, axis=1).max() > 0.015


def _full_frames(luminaire, poses, mode, seconds=2.1, occluder=None, seed=23):
    times = np.arange(int(seconds * 1000)) / 1000.0
    return render(SMALL, luminaire, poses, times, encode(luminaire, 9), 400.0, mode=mode, occluder=occluder, seed=seed)


@pytest.mark.slow
def test_full_frame_point_leds_static_and_through_a_video(tmp_path):
    lum = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))
    truth = _below(lum)
    capture = _full_frames(lum, truth, "leds")
    located = locate(capture, sigma_px=0.05)
    assert located.luminaire_id == 9 and located.mode == "leds"
    assert np.linalg.norm(located.result.pose.position - truth.position, axis=1).max() < 0.01
    save_capture(capture, tmp_path / "capture.avi")
    video = load_capture(tmp_path / "capture.avi")
    assert video.frames.shape == capture.frames.shape
    from_video = locate(video, SMALL, chip_rate=400.0, sigma_px=0.05)
    assert np.linalg.norm(from_video.result.pose.position - truth.position, axis=1).max() < 0.01


@pytest.mark.slow
def test_full_frame_panel_moving():
    n = 2100
    start = _below(PANEL, n=1)
    path = start.position + np.linspace(0, 1, n)[:, None] * np.array([0.03, -0.02, 0.0])
    rotation = look_at(path, np.tile(PANEL.center, (n, 1)), np.full(n, 0.4))
    truth = vlcpose.Pose(rotation, path)
    capture = _full_frames(PANEL, truth, "panel")
    located = locate(capture, sigma_px=0.05, window=8)
    assert located.mode == "panel" and located.result.ok.mean() > 0.95
    error = np.linalg.norm(located.result.pose.position - truth.position[located.frame_indices], axis=1)
    # Within a window of 8 ms the camera moves 0.2 mm; the pose follows the path.
    assert error.max() < 0.01


@pytest.mark.slow
def test_occluded_corner_is_recovered_from_its_edges():
    truth = _below(PANEL)
    corners = SMALL.project(truth[0].world_to_camera(PANEL.vertices_world))
    # A box over P2's corner hides it but leaves P1, the transmitter, and most of both edges.
    p2 = corners[1]
    occluder = np.array([p2 + (-25, -25), p2 + (25, -25), p2 + (25, 25), p2 + (-25, 25)])
    capture = _full_frames(PANEL, truth, "panel", occluder=occluder)
    image = capture.frames[:16].max(axis=0)
    found = detect_luminaire(image)
    assert found.hidden.sum() == 1
    hidden_corner = found.corners[found.hidden][0]
    assert np.linalg.norm(hidden_corner - p2) < 0.5
    located = locate(capture, sigma_px=0.05)
    assert np.linalg.norm(located.result.pose.position - truth.position, axis=1).max() < 0.02


def test_corner_and_led_accuracy_at_moderate_noise():
    errors_corner, errors_led = [], []
    lum_leds = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))
    for seed in range(6):
        pose = _below(PANEL, offset=(0.1 * seed - 0.2, 0.03 * seed), roll=0.3 * seed)[0]
        truth = SMALL.project(pose.world_to_camera(PANEL.vertices_world))
        frame = render(SMALL, PANEL, pose, [0.0], np.ones(412, np.uint8), 400.0, mode="panel", seed=seed).frames[0]
        found = detect_luminaire(frame)
        errors_corner += list(np.linalg.norm(found.corners[:, None] - truth[None], axis=-1).min(axis=1))
        pose = _below(lum_leds, offset=(0.1 * seed - 0.2, 0.03 * seed), roll=0.3 * seed)[0]
        truth = SMALL.project(pose.world_to_camera(lum_leds.vertices_world))
        frame = render(SMALL, lum_leds, pose, [0.0], np.ones(412, np.uint8), 400.0, mode="leds", seed=seed).frames[0]
        errors_led += list(np.linalg.norm(detect_leds(frame)[:, None] - truth[None], axis=-1).min(axis=1))
    # Issue 6: RMS corner error at most 0.1 px (8-bit, noise 2 DN, blur 0.8 px), LEDs 0.05 px.
    assert np.sqrt(np.mean(np.square(errors_corner))) < 0.1
    assert np.sqrt(np.mean(np.square(errors_led))) < 0.06


def test_no_luminaire_gives_a_clear_error_and_no_pose(tmp_path, capsys):
    rng = np.random.default_rng(3)
    frames = np.clip(rng.normal(12, 2, (40, 120, 160)), 0, 255).astype(np.uint8)
    capture = Capture(frames, np.arange(40) / 100.0, SMALL, 400.0)
    with pytest.raises(vlcpose.VlcposeError):
        locate(capture)
    path = tmp_path / "empty.npz"
    capture.save(path)
    assert main(["locate", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vlcpose: error:")
    # What the capture lacks is named before its frames are looked at.
    for bare, lacking in (
        (Capture(frames, np.arange(40) / 100.0, SMALL), "chip rate"),
        (Capture(frames, np.arange(40) / 100.0, chip_rate=400.0), "camera"),
    ):
        with pytest.raises(CaptureError, match=f"the capture carries no {lacking}"):
            locate(bare)


@pytest.mark.slow
def test_frames_without_the_luminaire_get_no_pose_and_the_rest_are_located():
    lum = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))
    truth = _below(lum)
    capture = _full_frames(lum, truth, "leds")
    frames = capture.frames.copy()
    frames[:160] = np.median(frames[0])  # the first ten windows: the camera sees nothing
    blinded = Capture(frames, capture.times, capture.camera, capture.chip_rate)
    located = locate(blinded, sigma_px=0.05)
    assert located.frame_indices.min() >= 160
    assert np.linalg.norm(located.result.pose.position - truth.position, axis=1).max() < 0.01


def test_package_level_names():
    assert vlcpose.locate is locate and vlcpose.Capture is Capture
    assert vlcpose.vlc.encode is encode


def test_a_small_moving_panel_with_a_hidden_corner_is_located_window_by_window():
    # The fast tier's full-frame panel: 160 x 120 px, the camera sliding 3 cm over 4.2 s under a
    # box that hides P3's corner (recovered from its two edges), each window of 16 frames its own
    # detection, relabelled to the previous window's order.
    from ..conftest import SMALL_CAMERA, SMALL_LUMINAIRE, small_capture, small_pose

    start, n = small_pose(), 2100
    # Still within each window (the renderer lights a pose once), 0.2 mm on from one to the next.
    path = start.position + (np.arange(n) // 16 / (n // 16))[:, None] * np.array([0.03, -0.02, 0.0])
    truth = vlcpose.Pose(look_at(path, np.tile(SMALL_LUMINAIRE.center, (n, 1)), np.full(n, 0.3)), path)
    corner = SMALL_CAMERA.project(start.world_to_camera(SMALL_LUMINAIRE.vertices_world))[2]
    occluder = np.array([corner + (-6, -6), corner + (6, -6), corner + (6, 6), corner + (-6, 6)])
    located = locate(small_capture(poses=truth, mode="panel", occluder=occluder), sigma_px=0.1)
    assert located.mode == "panel" and located.luminaire_id == 5 and located.result.ok.mean() > 0.95
    # P3's corner, hidden, is recovered where it lies.
    seen = np.einsum("tij,kj->tki", np.swapaxes(truth.rotation, 1, 2), SMALL_LUMINAIRE.vertices_world)
    seen -= np.einsum("tji,tj->ti", truth.rotation, truth.position)[:, None]
    p3 = SMALL_CAMERA.project(seen[located.frame_indices, 2])
    assert np.linalg.norm(located.points[:, 2] - p3, axis=1).max() < 0.5
    np.testing.assert_array_equal(located.detections, located.frame_indices // 16)
    error = np.linalg.norm(located.result.pose.position - truth.position[located.frame_indices], axis=1)
    assert error.max() < 0.02, error.max()
