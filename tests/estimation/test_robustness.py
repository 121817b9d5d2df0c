"""Issue 7's properties: arbitrary input gives a valid result or an error of ours, never garbage."""

import io
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import vlcpose
from vlcpose.cli.commands import main
from vlcpose.errors import CaptureError
from vlcpose.io import load_camera, load_capture
from vlcpose.model.capture import Capture
from vlcpose.sim import table2_camera, table2_luminaire
from vlcpose.vision import detect_leds, detect_luminaire
from vlcpose.vlc import decode, find_transmitter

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
@given(
    hnp.arrays(np.float64, st.sampled_from([(4, 2), (3, 4, 2), (1, 4, 2)]), elements=floats),
    st.sampled_from(sorted(vlcpose.SOLVERS)),
    st.sampled_from([LEVEL, TILTED]),
)
def test_solve_on_arbitrary_points(points, method, luminaire):
    try:
        result = vlcpose.solve(points, CAMERA, luminaire, method=method)
    except vlcpose.VlcposeError:
        return
    _check_result(result)


@settings(max_examples=150)
@given(
    hnp.arrays(np.float64, st.sampled_from([(4, 2), (6, 4, 2)]), elements=pixels),
    st.sampled_from(sorted(vlcpose.SOLVERS)),
)
def test_solve_on_arbitrary_finite_quadrilaterals(points, method):
    try:
        result = vlcpose.solve(points, CAMERA, TILTED, method=method)
    except vlcpose.VlcposeError:
        return
    _check_result(result)


SQUARE = np.array([[1.0, 1.0], [100.0, 1.0], [100.0, 100.0], [1.0, 100.0]])


def _check_projection(value, projected, width):
    """CAMERA.project (width 2) or .rays (width 3) of `value` that did not raise: one row per
    input row; a ray's depth 1."""
    given = np.asarray(value, dtype=float)
    assert projected.shape == given.shape[:-1] + (width,)
    if width == 3:  # rays on the plane z = 1
        depth = projected[..., 2]
        assert (depth[np.isfinite(depth)] == 1.0).all()


def _check_in_camera(found):
    """Section III's result for points that did not raise: a unit normal (NaN for a degenerate
    scene of a batch) and the vertices in front of the camera."""
    normals = found.normal_camera.reshape(-1, 3)
    finite = np.isfinite(normals).all(axis=1)
    assert np.allclose(np.linalg.norm(normals[finite], axis=1), 1.0)
    assert (found.vertices_camera.reshape(-1, 4, 3)[finite][..., 2] > 0).all()


@given(
    st.one_of(
        st.none(),
        st.text(max_size=5),
        st.integers(),
        st.lists(st.integers(), max_size=9),
        hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=5), elements=floats),
    )
)
def test_any_bad_argument_raises_ours(value):
    # Each call raises an error of ours, or (for a value it can take) returns what it promises.
    checks = (
        (lambda: vlcpose.solve(value, CAMERA, LEVEL), _check_result),
        (lambda: vlcpose.Luminaire(value), lambda lum: np.isfinite(lum.vertices_world).all() or pytest.fail("NaN")),
        (lambda: vlcpose.Pose(value, value), lambda _: pytest.fail("a pose from one array as rotation and position")),
        (lambda: CAMERA.project(value), lambda out: _check_projection(value, out, 2)),
        (lambda: CAMERA.rays(value), lambda out: _check_projection(value, out, 3)),
        (
            lambda: vlcpose.Camera.from_matrix(value, (640, 480)),
            lambda camera: (camera.fx > 0 and camera.fy > 0) or pytest.fail(f"{camera}"),
        ),
        (lambda: vlcpose.luminaire_in_camera(value, CAMERA, LEVEL), _check_in_camera),
        (lambda: vlcpose.solve(SQUARE, CAMERA, LEVEL, camera_height=value, method="vp4l-basic"), _check_result),
        (lambda: vlcpose.solve(SQUARE, CAMERA, LEVEL, edge_lines=value), _check_result),
    )
    for call, check in checks:
        try:
            returned = call()
        except vlcpose.VlcposeError:
            continue
        check(returned)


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
    # Each raises an error of ours, or returns points inside the image and an index of a track.
    def inside(points):
        height, width = image.shape[:2]
        assert np.isfinite(points).all() and (points >= -0.5).all()
        assert (points[:, 0] <= width - 0.5).all() and (points[:, 1] <= height - 0.5).all()

    def transmitter(index):
        assert isinstance(index, int) and 0 <= index < len(image)

    for call, check in (
        (lambda: detect_leds(image), inside),
        (lambda: detect_luminaire(image), lambda found: inside(found.corners[~found.hidden])),
        (lambda: find_transmitter(image), transmitter),
    ):
        try:
            returned = call()
        except vlcpose.VlcposeError:
            continue
        check(returned)


def _npz_bytes(**arrays):
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


@settings(max_examples=80)
@given(st.binary(max_size=400), st.integers(0, 399))
def test_corrupted_capture_files_are_rejected(tmp_path_factory, noise, position):
    folder = tmp_path_factory.mktemp("fuzz")
    frames = np.arange(128, dtype=np.uint8).reshape(2, 8, 8)
    good = _npz_bytes(
        frames=frames,
        times=np.array([0.0, 0.1]),
        meta=np.array(json.dumps({"camera": None, "chip_rate": 1.0, "roi_origin": None, "luminaire": None})),
    )
    corrupted = good[:position] + noise + good[position + len(noise) :]
    (folder / "capture.npz").write_bytes(corrupted)
    # The corrupted capture is refused, or, where the bytes changed only what no reader checks
    # (a zip header's date, say), read back as the capture written: never other frames.
    try:
        capture = load_capture(folder / "capture.npz")
    except vlcpose.VlcposeError:
        pass
    else:
        np.testing.assert_array_equal(capture.frames, frames)
        np.testing.assert_array_equal(capture.times, [0.0, 0.1])
        assert capture.chip_rate == 1.0 and capture.camera is None
    # Bytes as a camera file: refused, or a camera (bytes that happen to be JSON or YAML of one).
    for name in ("camera.json", "camera.yml"):
        (folder / name).write_bytes(noise)
        try:
            camera = load_camera(folder / name)
        except vlcpose.VlcposeError:
            continue
        assert isinstance(camera, vlcpose.Camera)
    (folder / "video.avi").write_bytes(noise)
    with pytest.raises(vlcpose.VlcposeError):
        load_capture(folder / "video.avi")


def test_npz_with_wrong_contents_is_rejected(tmp_path):
    cases = {
        "no_meta.npz": dict(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.0, 0.1])),
        "bad_times.npz": dict(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.1, 0.0]), meta=np.array("{}")),
        "bad_meta.npz": dict(frames=np.zeros((2, 8, 8), np.uint8), times=np.array([0.0, 0.1]), meta=np.array("[1")),
        "bad_camera.npz": dict(
            frames=np.zeros((2, 8, 8), np.uint8),
            times=np.array([0.0, 0.1]),
            meta=np.array(json.dumps({"camera": {"fx": -1}})),
        ),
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
    Capture(np.zeros((3, 16, 16), np.uint8), np.arange(3) / 10.0).save(tmp_path / "c.npz")
    cases.append((["locate", str(tmp_path / "c.npz"), "--camera", str(tmp_path / "partial.json")], "height"))
    for argv, message in cases:
        # Quiet: stderr holds the error alone, without the progress of reading.
        assert main(argv + ["--quiet"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("vlcpose: error:") and message in err[0], (argv, err)
