"""`vlcpose locate` through the stream: poses written as they are solved (JSON lines, CSV, JSON),
--live on a file played in real time and on a stream served from 127.0.0.1, interrupted runs,
a stalled source."""

from __future__ import annotations

import csv
import functools
import http.server
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from vlcpose.cli import main
from vlcpose.cli.sink import signals_held
from vlcpose.io import save_capture
from vlcpose.model.capture import camera_to_dict

from ..conftest import SMALL_CAMERA


@pytest.fixture(scope="module")
def poses(small_capture_file) -> int:
    """How many poses `vlcpose.locate` gives of the small capture (the command writes as many)."""
    import vlcpose
    from vlcpose.io import load_capture

    return len(vlcpose.locate(load_capture(small_capture_file), sigma_px=0.1))


# Frames of the fast capture below.
FAST = 4000


def _lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def _camera_file(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(camera_to_dict(SMALL_CAMERA)))
    return str(path)


def test_out_dash_writes_json_lines_on_stdout_one_per_pose_with_its_time_and_latency(small_capture_file, capsys, poses):
    assert main(["locate", str(small_capture_file), "--quiet", "--out", "-"]) == 0
    out, err = capsys.readouterr()
    rows = _lines(out)
    assert len(rows) == poses and {row["status"] for row in rows} == {"ok"}
    assert [row["frame"] for row in rows] == sorted(row["frame"] for row in rows)
    assert all(row["latency_ms"] >= 0 and row["time_s"] == row["frame"] / 500.0 for row in rows)
    assert rows[0]["luminaire_ids"] == [5] and len(rows[0]["covariance_rad_m"]) == 6
    # The summary goes to stderr, leaving stdout to the poses.
    assert f"{poses} poses from " in err and f", {poses} ok; first fix at" in err


@pytest.mark.slow
def test_each_pose_file_kind_holds_the_same_poses(small_capture_file, tmp_path, capsys, poses):
    for name in ("p.csv", "p.json", "p.jsonl"):
        assert main(["locate", str(small_capture_file), "--quiet", "--out", str(tmp_path / name)]) == 0
    with open(tmp_path / "p.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    document = json.loads((tmp_path / "p.json").read_text())
    lines = _lines((tmp_path / "p.jsonl").read_text())
    assert len(table) == len(document["poses"]) == len(lines) == poses
    assert document["luminaire_id"] == 5 and document["stopped"] is None and document["poses_written"] == poses
    for rows in (document["poses"], lines):
        np.testing.assert_array_equal([r["x_m"] for r in rows], [float(r["x_m"]) for r in table])
    capsys.readouterr()


@pytest.fixture(scope="module")
def fast_capture_file(tmp_path_factory):
    """The small scene at 2000 fps and 800 chips/s, 2 s: two VLC frames in its first 1.05 s, as a
    lossless video."""
    from vlcpose.sim.render import render
    from vlcpose.vlc import encode

    from ..conftest import SMALL_LUMINAIRE, small_pose

    capture = render(
        SMALL_CAMERA, SMALL_LUMINAIRE, small_pose(), np.arange(FAST) / 2000.0, encode(SMALL_LUMINAIRE, 5), 800.0, seed=2
    )
    path = tmp_path_factory.mktemp("fast") / "fast.mkv"
    save_capture(capture, path)
    return path


@pytest.mark.slow
def test_live_plays_a_file_in_real_time_and_locates_it(fast_capture_file, capsys):
    started = time.monotonic()
    # A queue for every frame: the locator may lag the camera's 2000 fps and catch up, dropping none.
    argv = ["locate", "--live", str(fast_capture_file), "--realtime", "--queue", "4096", "--quiet", "--out", "-"]
    assert main(argv) == 0
    elapsed = time.monotonic() - started
    out, err = capsys.readouterr()
    rows = _lines(out)
    # Played at its own rate: no sooner than its 2 s.
    assert elapsed >= (FAST - 1) / 2000.0
    assert rows and rows[-1]["status"] == "ok" and f"{FAST} frames delivered, 0 dropped" in err and "latency" in err
    assert "source " in err and "video" in err


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture
def server(fast_capture_file):
    """An HTTP server on 127.0.0.1 serving the fast capture's folder."""
    handler = functools.partial(_Quiet, directory=str(fast_capture_file.parent))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


@pytest.mark.slow
def test_live_locates_a_stream_served_from_localhost_as_the_file(server, fast_capture_file, tmp_path, capsys):
    url = f"{server}/{fast_capture_file.name}"
    camera = _camera_file(tmp_path)
    args = ["--camera", camera, "--chip-rate", "800", "--quiet", "--geometry", "own-window"]
    assert main(["locate", "--live", url, *args, "--out", str(tmp_path / "net.jsonl")]) == 0
    assert main(["locate", str(fast_capture_file), "--quiet", "--out", str(tmp_path / "file.jsonl")]) == 0
    served, read = _lines((tmp_path / "net.jsonl").read_text()), _lines((tmp_path / "file.jsonl").read_text())
    assert len(served) == len(read) > 0
    # Lossless through HTTP and FFmpeg: the same poses.
    np.testing.assert_array_equal([r["z_m"] for r in served], [r["z_m"] for r in read])
    assert "source http://127.0.0.1" in capsys.readouterr().out


def test_a_stalled_stream_times_out_naming_it(tmp_path, capsys):
    # A server that accepts and then says nothing.
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    url = f"http://127.0.0.1:{listener.getsockname()[1]}/camera.mkv"
    camera = _camera_file(tmp_path)
    try:
        assert main(["locate", "--live", url, "--camera", camera, "--chip-rate", "800", "--timeout", "0.5"]) == 2
    finally:
        listener.close()
    err = capsys.readouterr().err
    assert url in err and "vlcpose: error: " in err


# The fast capture played in real time at an eighth of its rates (the same chips a frame): the
# run lasts 16 s at least, its poses from about 7 s on, so that a signal comes before its end. At
# half its rates (4 s) a loaded machine's locator lagged the source by seconds and then caught up
# with the last frames in one burst, ending before the signal came (.ci/run, Dec 24); at a quarter
# (8 s) that still happened once in four runs of the slow tier on two workers (Dec 24, 08:50).
SLOWED = ["--realtime", "--fps", "250", "--chip-rate", "100", "--queue", "8192"]


def _run_until_rows(argv, path, rows: int = 4, deadline: float = 120.0):
    """A `vlcpose` subprocess, once `path` holds `rows` lines (a CSV's header one of them), or it ended."""
    # SIGINT as a terminal's Ctrl-C gives it: a test runner's worker may ignore it, and a child
    # would inherit that (Python then installs no KeyboardInterrupt).
    process = subprocess.Popen(
        [sys.executable, "-m", "vlcpose.cli", *argv],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    end = time.monotonic() + deadline
    while time.monotonic() < end and process.poll() is None:
        if path.exists() and path.read_text().count("\n") >= rows:
            break
        time.sleep(0.05)
    return process


@pytest.mark.slow
@pytest.mark.parametrize(("name", "stop"), [("p.json", signal.SIGTERM), ("p.csv", signal.SIGINT)])
def test_an_interrupted_run_leaves_a_valid_pose_file_and_says_where_it_stopped(fast_capture_file, tmp_path, name, stop):
    out = tmp_path / name
    argv = ["locate", str(fast_capture_file), *SLOWED, "--quiet", "--out", str(out)]
    process = _run_until_rows(argv, out)
    assert process.poll() is None, process.stderr.read()
    process.send_signal(stop)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and "after" in err and f"poses written to {out}" in err
    if name.endswith(".json"):
        document = json.loads(out.read_text())
        rows = document["poses"]
        assert document["stopped"] == "terminated (SIGTERM)" and document["poses_written"] == len(rows)
    else:
        with open(out, newline="") as handle:
            rows = list(csv.DictReader(handle))
        assert "interrupted (Ctrl-C)" in err
    assert len(rows) >= 3 and all(row["status"] == "ok" for row in rows)
    assert int(rows[-1]["frame"]) < FAST - 1


@pytest.mark.slow
def test_a_killed_run_leaves_json_lines_of_whole_poses(fast_capture_file, tmp_path):
    out = tmp_path / "p.jsonl"
    argv = ["locate", str(fast_capture_file), *SLOWED, "--quiet", "--out", str(out)]
    process = _run_until_rows(argv, out)
    os.kill(process.pid, signal.SIGKILL)
    process.communicate(timeout=60)
    rows = _lines(out.read_text())
    assert len(rows) >= 3 and all(row["status"] == "ok" for row in rows) and rows[-1]["frame"] < FAST - 1


@pytest.mark.slow
def test_a_video_cut_short_is_located_up_to_its_cut_and_says_so(fast_capture_file, tmp_path, capsys):
    cut = tmp_path / "cut.mkv"
    data = fast_capture_file.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.95)])
    (tmp_path / "cut.mkv.json").write_text((fast_capture_file.parent / "fast.mkv.json").read_text())
    assert main(["locate", str(cut), "--quiet", "--out", str(tmp_path / "cut.json")]) == 0
    err = capsys.readouterr().err
    assert "the source ended after" in err and f"of the {FAST} frames it announced" in err
    assert len(json.loads((tmp_path / "cut.json").read_text())["poses"]) > 0


def test_device_controls_need_live_and_a_missing_device_is_named(small_capture_file, tmp_path, capsys):
    assert main(["locate", str(small_capture_file), "--exposure", "0.001"]) == 2
    assert "only with --live" in capsys.readouterr().err
    camera = _camera_file(tmp_path)
    assert main(["locate", "--live", "/dev/video99", "--camera", camera, "--chip-rate", "66"]) == 2
    assert "/dev/video99" in capsys.readouterr().err


def test_a_signal_during_a_row_waits_for_the_row_and_its_count():
    # The pose file's row and the count that the JSON document's poses_written reports are written
    # with SIGTERM and SIGINT held: a signal sent meanwhile reaches its handler once both are done.
    caught = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: caught.append(signum))
    # Python's own SIGINT handler, which a test runner's worker may have replaced (xdist ignores it).
    interrupt = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with signals_held():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            assert caught == []
        assert caught == [signal.SIGTERM]
        with pytest.raises(KeyboardInterrupt), signals_held():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            caught.append("still inside")
        assert caught == [signal.SIGTERM, "still inside"]
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, interrupt)
