"""Issue 7's properties: arbitrary input gives a valid result or an error of ours, never garbage."""

import io
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import vlcpose
from vlcpose.capture import Capture, CaptureError
from vlcpose.cli import main
from vlcpose.io import load_camera, load_capture
from vlcpose.sim import random_scenes, table2_camera, table2_luminaire
from vlcpose.vlc import decode, find_transmitter
from vlcpose.vision import detect_leds, detect_luminaire

CAMERA = table2_camera()
LEVEL = table2_luminaire(0.4, 0.0)
TILTED = table2_luminaire(0.4, 20.0)
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
pixels = st.floats(-1e4, 1e4, allow_nan=False)


def _check_result(result):
    ok = np.atleast_1d(result.ok)
    position = result.pose.position.reshape(-1, 3)
    rotation = result.pose.rotation.reshape(-1, 3, 3)
    assert np.isfinite(position[ok]).all() and np.isfinite(rotation[ok]).all()
    assert set(np.atleast_1d(result.status)) <= set(vlcpose.status.MEANINGS)


@settings(max_examples=150)
@given(hnp.arrays(np.float64, st.sampled_from([(4, 2), (3, 4, 2), (1, 4, 2)]), elements=floats),
       st.sampled_from(sorted(vlcpose.SOLVERS)), st.sampled_from([LEVEL, TILTED]))
def test_solve_on_arbitrary_points(points, method, luminaire):
    try:
        result = vlcpose.solve(points, CAMERA, luminaire, method=method)
    except vlcpose.VlcposeError:
        return
    _check_result(result)


@settings(max_examples=150)
@given(hnp.arrays(np.float64, st.sampled_from([(4, 2), (6, 4, 2)]), elements=pixels),
       st.sampled_from(sorted(vlcpose.SOLVERS)))
def test_solve_on_arbitrary_finite_quadrilaterals(points, method):
    try:
        result = vlcpose.solve(points, CAMERA, TILTED, method=method)
    except vlcpose.VlcposeError:
        return
    _check_result(result)


@given(st.one_of(st.none(), st.text(max_size=5), st.integers(), st.lists(st.integers(), max_size=9),
                 hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=5), elements=floats)))
def test_any_bad_argument_raises_ours(value):
    for call in (
        lambda: vlcpose.solve(value, CAMERA, LEVEL),
        lambda: vlcpose.Luminaire(value),
        lambda: vlcpose.Pose(value, value),
        lambda: CAMERA.project(value),
        lambda: CAMERA.rays(value),
        lambda: vlcpose.Camera.from_matrix(value, (640, 480)),
        lambda: vlcpose.luminaire_in_camera(value, CAMERA, LEVEL),
        lambda: vlcpose.solve(np.zeros((4, 2)) + [[1, 1], [100, 1], [100, 100], [1, 100]], CAMERA, LEVEL,
                              camera_height=value, method="vp4l-basic"),
        lambda: vlcpose.solve(np.zeros((4, 2)) + [[1, 1], [100, 1], [100, 100], [1, 100]], CAMERA, LEVEL,
                              edge_lines=value),
    ):
        try:
            call()
        except vlcpose.VlcposeError:
            pass


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(hnp.arrays(np.float64, st.integers(0, 3000), elements=st.floats(-1e6, 1e6)), st.floats(1.0, 5000.0))
def test_decode_never_crashes_nor_invents_packets(samples, chip_rate):
    times = np.arange(samples.size) / 1500.0
    assert decode(samples, times, chip_rate) == []


def test_decode_rejects_non_streams():
    for samples, times in ((np.zeros((3, 2)), np.zeros((3, 2))), ([1, 2, 3], [0, 0, 1]), ("abc", [0, 1, 2])):
        with pytest.raises(vlcpose.VlcposeError):
            decode(samples, times, 750.0)


@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=30), elements=floats))
def test_detectors_and_transmitter_search_raise_ours(image):
    for call in (lambda: detect_leds(image), lambda: detect_luminaire(image), lambda: find_transmitter(image)):
        try:
            call()
        except vlcpose.VlcposeError:
            pass


def _npz_bytes(**arrays):
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


@settings(max_examples=80)
@given(st.binary(max_size=400), st.integers(0, 399))
def test_corrupted_capture_files_are_rejected(tmp_path_factory, noise, position):
    folder = tmp_path_factory.mktemp("fuzz")
    good = _npz_bytes(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.0, 0.1]),
                      meta=np.array(json.dumps({"camera": None, "chip_rate": 1.0, "roi_origin": None, "luminaire": None})))
    corrupted = good[:position] + noise + good[position + len(noise):]
    for name, payload in (("capture.npz", corrupted), ("camera.json", noise), ("camera.yml", noise),
                          ("video.avi", noise)):
        path = folder / name
        path.write_bytes(payload)
        try:
            (load_camera if name.startswith("camera") else load_capture)(path)
        except vlcpose.VlcposeError:
            pass


def test_npz_with_wrong_contents_is_rejected(tmp_path):
    cases = {
        "no_meta.npz": dict(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.0, 0.1])),
        "bad_times.npz": dict(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.1, 0.0]), meta=np.array("{}")),
        "bad_meta.npz": dict(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.0, 0.1]), meta=np.array("[1")),
        "bad_camera.npz": dict(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.0, 0.1]),
                               meta=np.array(json.dumps({"camera": {"fx": -1}}))),
    }
    for name, arrays in cases.items():
        np.savez(tmp_path / name, **arrays)
        with pytest.raises(CaptureError):
            load_capture(tmp_path / name)


def test_cli_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "partial.json").write_text(json.dumps({"fx": 1, "fy": 1, "cx": 0, "cy": 0, "width": 10}))
    (tmp_path / "bad.avi").write_bytes(b"\x00" * 64)
    cases = [
        (["locate", str(tmp_path / "missing.npz")], "does not exist"),
        (["locate", str(tmp_path / "bad.avi")], "video"),
        (["locate", str(tmp_path / "bad.avi"), "--camera", str(tmp_path / "partial.json")], "video"),
    ]
    s = random_scenes(2, seed=1)
    Capture(np.zeros((3, 16, 16), np.uint8), np.arange(3) / 10.0).save(tmp_path / "c.npz")
    cases.append((["locate", str(tmp_path / "c.npz"), "--camera", str(tmp_path / "partial.json")], "height"))
    for argv, message in cases:
        # Quiet: stderr holds the error alone, without the progress of reading.
        assert main(argv + ["--quiet"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("vlcpose: error:") and message in err[0], (argv, err)
    assert s is not None
