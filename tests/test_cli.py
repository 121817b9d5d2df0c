"""The `vlcpose` command as a user meets it: flags, files, errors and progress (cli.py)."""

import csv
import json

import numpy as np
import pytest

import vlcpose
from vlcpose.cli import main
from vlcpose.io import save_capture, sidecar_path
from vlcpose.sim import look_at
from vlcpose.sim.paper import experiment_scenes
from vlcpose.sim.render import render
from vlcpose.vlc import encode

CAMERA = vlcpose.Camera(300.0, 300.0, 79.5, 59.5, 160, 120)
LUMINAIRE = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))


def _small_capture(frames=20):
    position = np.array([2.55, 2.46, 1.0])
    pose = vlcpose.Pose(look_at(position[None], LUMINAIRE.center[None], np.array([0.3]))[0], position)
    return render(CAMERA, LUMINAIRE, pose, np.arange(frames) / 500.0, encode(LUMINAIRE, 5), 200.0, seed=2)


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vlcpose: error: "), err
    return err[0][len("vlcpose: error: "):]


def test_render_then_locate_needs_no_other_flag(tmp_path, capsys):
    video = tmp_path / "cap.mkv"
    assert main(["render", "--out", str(video), "--quiet"]) == 0
    assert sidecar_path(video).is_file() and "cap.mkv.json" in capsys.readouterr().out
    poses = tmp_path / "poses.csv"
    assert main(["locate", str(video), "--quiet", "--sigma-px", "0.05", "--out", str(poses)]) == 0
    out, err = capsys.readouterr()
    # --quiet: no progress (a compile's announcement, where the solvers were not built, is no progress).
    assert [line for line in err.splitlines() if not line.startswith("vlcpose: compiling")] == []
    with open(poses, newline="") as handle:
        rows = list(csv.DictReader(handle))
    truth = experiment_scenes(False, 1, 1).poses[4]
    last = rows[-1]
    assert abs(float(last["x_m"]) - truth.position[0]) < 0.005 and last["status"] == "ok"
    # Degrees, as the console prints them.
    phi = np.degrees(truth.euler()[0])
    assert abs(float(last["phi_deg"]) - phi) < 0.1 and f"{float(last['phi_deg']):8.3f}" in out
    assert json.loads(last["covariance_rad_m"])[3][3] > 0


def test_errors_name_the_flags(tmp_path, capsys, monkeypatch):
    capture = _small_capture()
    save_capture(capture, tmp_path / "cap.avi")
    sidecar_path(tmp_path / "cap.avi").unlink()
    # What is missing is told before the frames are read, not after.
    monkeypatch.setattr(vlcpose.io, "_load_video", None)
    monkeypatch.setattr(vlcpose.io, "_load_folder", None)
    assert main(["locate", str(tmp_path / "cap.avi"), "--quiet"]) == 2
    assert _error(capsys) == "the capture carries no camera and no chip rate: pass --camera and --chip-rate"
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"fx": 300, "fy": 300, "cx": 79.5, "cy": 59.5, "width": 160, "height": 120}))
    assert main(["locate", str(tmp_path / "cap.avi"), "--quiet", "--camera", str(camera)]) == 2
    assert _error(capsys).endswith("carries no chip rate: pass --chip-rate")
    save_capture(capture, tmp_path / "frames")
    sidecar_path(tmp_path / "frames").unlink()
    assert main(["locate", str(tmp_path / "frames"), "--quiet"]) == 2
    assert _error(capsys) == ("the capture carries no camera and no chip rate and no frame rate:"
                              " pass --camera and --chip-rate and --fps")
    assert main(["locate", str(tmp_path / "frames"), "--quiet", "--camera", str(camera), "--chip-rate", "66"]) == 2
    assert _error(capsys) == "the capture carries no frame rate: pass --fps"
    for seconds, least, extra in (("3", "12.5", ["--full-frames"]), ("1", "1.38", [])):
        assert main(["render", "--out", str(tmp_path / "short.npz"), "--seconds", seconds, *extra]) == 2
        assert _error(capsys).endswith(f"--seconds must be at least {least}")
    assert not (tmp_path / "short.npz").exists()


@pytest.mark.parametrize("argv, message", [
    (["locate", "c.npz", "--chip-rate", "-5"], "argument --chip-rate: must be above 0"),
    (["locate", "c.npz", "--fps", "nan"], "argument --fps: must be above 0"),
    (["locate", "c.npz", "--out", "poses.txt"], "argument --out: expected poses.csv or poses.json"),
    (["render", "--out", "c.npz", "--seconds", "0"], "argument --seconds: must be above 0"),
    (["simulate", "--runs", "0"], "argument --runs: must be above 0"),
    (["simulate", "--height-range", "2", "1"], "argument --height-range: the lowest height comes first"),
])
def test_bad_flag_values_are_refused_by_name(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2 and message in capsys.readouterr().err


def test_render_refuses_an_unknown_output_before_rendering(tmp_path, capsys):
    assert main(["render", "--out", str(tmp_path / "cap.txt")]) == 2
    assert "expected .npz, a folder name or a video" in _error(capsys)


def test_progress_is_plain_lines_off_a_terminal(tmp_path, capsys):
    _small_capture(frames=40).save(tmp_path / "c.npz")
    main(["locate", str(tmp_path / "c.npz")])
    lines = capsys.readouterr().err.splitlines()
    reading = [line for line in lines if line.startswith(f"reading {tmp_path / 'c.npz'}: ")]
    assert reading[-1].endswith("40/40 frames (100%)") and "\r" not in "".join(lines)
