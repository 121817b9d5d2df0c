"""The `vlcpose` command as a user meets it: flags, files, errors and progress (cli.py)."""

import ast
import csv
import json

import numpy as np
import pytest

import vlcpose
from vlcpose.cli.commands import main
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
    return err[0][len("vlcpose: error: ") :]


@pytest.mark.slow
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
    monkeypatch.setattr(vlcpose.io.captures, "_load_video", None)
    monkeypatch.setattr(vlcpose.io.captures, "_load_folder", None)
    assert main(["locate", str(tmp_path / "cap.avi"), "--quiet"]) == 2
    assert _error(capsys) == "the capture carries no camera and no chip rate: pass --camera and --chip-rate"
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"fx": 300, "fy": 300, "cx": 79.5, "cy": 59.5, "width": 160, "height": 120}))
    assert main(["locate", str(tmp_path / "cap.avi"), "--quiet", "--camera", str(camera)]) == 2
    assert _error(capsys).endswith("carries no chip rate: pass --chip-rate")
    save_capture(capture, tmp_path / "frames")
    sidecar_path(tmp_path / "frames").unlink()
    assert main(["locate", str(tmp_path / "frames"), "--quiet"]) == 2
    assert _error(capsys) == (
        "the capture carries no camera and no chip rate and no frame rate: pass --camera and --chip-rate and --fps"
    )
    assert main(["locate", str(tmp_path / "frames"), "--quiet", "--camera", str(camera), "--chip-rate", "66"]) == 2
    assert _error(capsys) == "the capture carries no frame rate: pass --fps"
    for seconds, least, extra in (("3", "12.5", ["--full-frames"]), ("1", "1.38", [])):
        assert main(["render", "--out", str(tmp_path / "short.npz"), "--seconds", seconds, *extra]) == 2
        assert _error(capsys).endswith(f"--seconds must be at least {least}")
    assert not (tmp_path / "short.npz").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["locate", "c.npz", "--chip-rate", "-5"], "argument --chip-rate: must be above 0"),
        (["locate", "c.npz", "--fps", "nan"], "argument --fps: must be above 0"),
        (["locate", "c.npz", "--out", "poses.txt"], "argument --out: expected poses.csv or poses.json"),
        (["render", "--out", "c.npz", "--seconds", "0"], "argument --seconds: must be above 0"),
        (["simulate", "--runs", "0"], "argument --runs: must be above 0"),
        (["simulate", "--height-range", "2", "1"], "argument --height-range: the lowest height comes first"),
        (["simulate", "--runs", "many"], "argument --runs: expected an integer, got 'many'"),
        (["simulate", "--sigma", "loud"], "argument --sigma: expected a number, got 'loud'"),
        (["simulate", "--sigma", "-1"], "argument --sigma: must be at least 0, got '-1'"),
        (
            ["render", "--out", "p.jpg", "--beacons", "s.yaml", "--jpeg-quality", "101"],
            "argument --jpeg-quality: must be 0 (PNG) or 1-100, got '101'",
        ),
        (["render", "--out", "c.npz", "--camera", "cam.json"], "argument --camera: only with --site or --beacons"),
        (["locate", "c.npz", "--smooth"], "argument --smooth: only with --track"),
    ],
)
def test_bad_flag_values_are_refused_by_name(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2 and message in capsys.readouterr().err


def test_render_refuses_a_site_and_beacons_together(tmp_path, capsys):
    assert main(["render", "--out", str(tmp_path / "c.npz"), "--site", "a.yaml", "--beacons", "b.yaml"]) == 2
    assert _error(capsys) == (
        "--site renders a capture of a site's luminaires, --beacons photos of its tone beacons: give one of them"
    )


def test_render_refuses_an_unknown_output_before_rendering(tmp_path, capsys):
    assert main(["render", "--out", str(tmp_path / "cap.txt")]) == 2
    assert "expected .npz, a folder name or a video" in _error(capsys)


def test_progress_is_plain_lines_off_a_terminal_and_quiet_is_silent(small_capture_file, capsys):
    assert main(["locate", str(small_capture_file)]) == 0
    out, err = capsys.readouterr()
    lines = err.splitlines()
    reading = [line for line in lines if line.startswith(f"reading {small_capture_file}: ")]
    assert reading[-1].endswith("2100/2100 frames (100%)") and "\r" not in "".join(lines)
    # A line per tenth of each step's work, and the same result printed with --quiet.
    assert [line.rsplit(" ", 1)[-1] for line in reading] == [f"({p}%)" for p in range(10, 101, 10)]
    assert main(["locate", str(small_capture_file), "--quiet"]) == 0
    quiet_out, quiet_err = capsys.readouterr()
    assert quiet_err == "" and quiet_out == out


# --- Every flag of `simulate` and `solvers-demo`, each measured by what it changes. ---


def _simulate(capsys, *flags) -> tuple[str, dict]:
    """`vlcpose simulate --runs 100 FLAGS`: its header line and {method: (E_P mean, median, p95
    in cm, [E_O phi, theta, psi] deg, ok share)}."""
    assert main(["simulate", "--runs", "100", *flags]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1].startswith("E_P in cm over all runs")
    table = {}
    for line in lines[2:-1]:
        name, mean, median, p95, euler, ok = line.split()
        table[name] = (
            float(mean[:-1]),
            float(median[:-1]),
            float(p95[:-1]),
            [float(v) for v in euler.split("/")],
            float(ok[:-1]) / 100,
        )
    return lines[0], table


def test_simulate_runs_the_methods_asked_over_the_runs_and_seed_asked(capsys):
    header, table = _simulate(capsys)
    assert header.startswith("100 runs, seed 0: width 0.4 m, tilt 0 deg") and list(table) == ["ml", "vp4l"]
    # Seed 0: ml 2.14 cm, vp4l 7.81 cm (the paper's Fig. 3(a): about 10 cm for V-P4L 3D).
    assert 1.5 < table["ml"][0] < 3.0 and 5.0 < table["vp4l"][0] < 11.0
    header, other = _simulate(capsys, "--method", "vp4l-basic", "absolute", "--seed", "3")
    assert header.startswith("100 runs, seed 3") and list(other) == ["vp4l-basic", "absolute"]
    _, again = _simulate(capsys, "--method", "vp4l-basic", "absolute", "--seed", "3")
    assert again == other
    _, reseeded = _simulate(capsys, "--method", "vp4l-basic", "absolute", "--seed", "4")
    assert reseeded["absolute"][0] != other["absolute"][0]
    assert main(["simulate", "--runs", "7", "--method", "ml"]) == 0
    assert capsys.readouterr().out.startswith("7 runs, seed 0")


def test_simulate_noise_flags_scale_the_error_as_the_noise_does(capsys):
    _, base = _simulate(capsys, "--method", "ml")
    _, louder = _simulate(capsys, "--method", "ml", "--sigma", "4")
    _, averaged = _simulate(capsys, "--method", "ml", "--images", "80")
    _, silent = _simulate(capsys, "--method", "ml", "--sigma", "0")
    # The same draws at twice the noise: twice the error (seed 0: 4.28 / 2.14 cm). Four times the
    # images: about half the noise (seed 0: 1.25 / 2.14, fresh draws). No noise: exact.
    assert 1.9 < louder["ml"][0] / base["ml"][0] < 2.1
    assert 0.4 < averaged["ml"][0] / base["ml"][0] < 0.7
    assert silent["ml"][:3] == (0.0, 0.0, 0.0) and silent["ml"][3] == [0.0, 0.0, 0.0]


def test_simulate_scene_flags_change_the_scenes(capsys):
    _, base = _simulate(capsys, "--method", "ml", "vp4l", "vp4l-basic")
    _, wide = _simulate(capsys, "--method", "ml", "--width", "0.8")
    _, near = _simulate(capsys, "--method", "ml", "--height-range", "1.5", "2.0")
    _, known = _simulate(capsys, "--method", "vp4l", "--known-height")
    # Seed 0: a luminaire twice as wide 1.33 cm against 2.14; cameras 1.5-2 m high, nearer the
    # ceiling, 1.28; the height given to vp4l 5.73 against 7.81.
    assert wide["ml"][0] < 0.75 * base["ml"][0] and near["ml"][0] < 0.75 * base["ml"][0]
    assert known["vp4l"][0] < 0.85 * base["vp4l"][0]
    header, tilted = _simulate(capsys, "--method", "vp4l-basic", "--tilt", "20")
    assert "tilt 20 deg about (0.0, 1.0, 0.0)" in header
    # Basic V-P4L assumes a level luminaire: tilted about Y it flags every pose "not-level"; tilted
    # about the vertical, the luminaire stays level and every pose is ok again.
    assert base["vp4l-basic"][4] == 1.0 and tilted["vp4l-basic"][4] == 0.0
    header, turned = _simulate(capsys, "--method", "vp4l-basic", "--tilt", "20", "--tilt-axis", "0", "0", "1")
    assert "about (0.0, 0.0, 1.0)" in header and turned["vp4l-basic"][4] == 1.0


def _solvers_demo(capsys, *flags) -> tuple[str, np.ndarray, np.ndarray, dict]:
    """`vlcpose solvers-demo FLAGS`: its header, the image points (4, 2), the true position and
    {method: (position error cm, status)}."""
    assert main(["solvers-demo", *flags]) == 0
    lines = capsys.readouterr().out.splitlines()
    points = np.array(ast.literal_eval(lines[1].split(": ", 1)[1]))
    truth = np.array([float(v) for v in lines[2].split("(")[1].split(")")[0].split(",")])
    methods = {}
    for line in lines[3:]:
        label = line[:26].strip()
        methods[label] = (float(line.split("error")[1].split("cm")[0]), line.split("status")[1].strip())
    return lines[0], points, truth, methods


def test_solvers_demo_solves_the_scene_its_flags_make_with_every_method(capsys):
    from vlcpose.sim import random_scenes, table2_luminaire

    header, points, truth, methods = _solvers_demo(
        capsys, "--tilt", "0", "--width", "0.8", "--sigma", "0", "--seed", "3"
    )
    assert header.startswith("Table II scene: luminaire 1.20 m x 0.80 m at the ceiling centre, tilted 0 deg")
    scene = random_scenes(1, luminaire=table2_luminaire(width=0.8, tilt_deg=0.0), seed=3)
    # No noise: the points printed are the scene's own, and every method is exact on them (the
    # height search of vp4l-dh to its grid: 0.35 cm).
    np.testing.assert_allclose(points, scene.pixels[0], atol=0.005)
    np.testing.assert_allclose(truth, scene.poses.position[0], atol=5e-5)
    assert set(methods) == set(vlcpose.SOLVERS) | {"vp4l-dh (height known)"}
    assert all(status == "ok" for _, status in methods.values())
    assert max(error for name, (error, _) in methods.items() if name != "vp4l-dh") == 0.0
    assert methods["vp4l-dh"][0] < 1.0
    # The default scene (tilt 20, width 0.4, seed 7): basic V-P4L's level model fails.
    _, _, default_truth, tilted = _solvers_demo(capsys, "--sigma", "0")
    assert tilted["vp4l-basic"][1] == "not-level" and not np.allclose(default_truth, truth)
    # Each error printed is the distance, in cm, between the position printed and the truth's
    # (to the 0.1 mm the positions are printed to): basic V-P4L's is 82 cm.
    assert main(["solvers-demo"]) == 0
    lines = capsys.readouterr().out.splitlines()
    true_position = np.array([float(v) for v in lines[2].split("(")[1].split(")")[0].split(",")])
    for line in lines[3:]:
        position = np.array([float(v) for v in line.split("position (")[1].split(")")[0].split(",")])
        error = float(line.split("error")[1].split("cm")[0])
        assert abs(error - 100 * np.linalg.norm(position - true_position)) < 0.03, line


def test_solvers_demo_noise_is_sigma_over_the_root_of_the_images(capsys):
    from vlcpose.sim import random_scenes, table2_luminaire

    clean = random_scenes(1, luminaire=table2_luminaire(width=0.4, tilt_deg=20.0), seed=7).pixels[0]
    spread = {}
    for images in (1, 100):
        _, points, _, _ = _solvers_demo(capsys, "--images", str(images))
        spread[images] = np.sqrt(np.mean((points - clean) ** 2))
    # Seed 7: 2.64 px for one image at sigma 2, 0.17 px for 100; their ratio (10 in law) is
    # 5.9-15.5 over seeds 7-11.
    assert 1.0 < spread[1] < 3.5 and spread[1] / spread[100] > 5
    _, louder, _, _ = _solvers_demo(capsys, "--images", "1", "--sigma", "4")
    np.testing.assert_allclose(louder - clean, 2 * (_solvers_demo(capsys, "--images", "1")[1] - clean), atol=0.011)


# --- Every flag of `locate` on a capture (the photo flags: tests/cli/test_photos.py). ---


def _poses(path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _xyz(rows) -> np.ndarray:
    return np.array([[float(row[f"{axis}_m"]) for axis in "xyz"] for row in rows])


@pytest.mark.slow
def test_locate_each_method_gives_its_own_poses_and_ml_alone_a_covariance(small_capture_file, tmp_path, capsys):
    from ..conftest import SMALL_POSITION

    positions = {}
    for method in sorted(vlcpose.SOLVERS):
        out = tmp_path / f"{method}.csv"
        assert main(["locate", str(small_capture_file), "--quiet", "--method", method, "--out", str(out)]) == 0
        rows = _poses(out)
        # From the first decode on, received at the slowest clock admitted (3.634 s of 4.2).
        assert len(rows) == 283 and {row["status"] for row in rows} == {"ok"}
        assert ("covariance_rad_m" in rows[0]) == (method == "ml")
        positions[method] = _xyz(rows)
        # Seed 2's worst frame: 12.5-13.0 mm from the truth whichever the method.
        assert np.abs(positions[method] - SMALL_POSITION).max() < 0.015, method
    assert not np.array_equal(positions["ml"], positions["absolute"])
    assert not np.array_equal(positions["vp4l"], positions["absolute"])
    capsys.readouterr()


def test_locate_sigma_px_scales_the_covariance_and_leaves_the_pose(small_capture_file, tmp_path):
    for sigma in ("0.1", "0.3"):
        assert (
            main(
                [
                    "locate",
                    str(small_capture_file),
                    "--quiet",
                    "--sigma-px",
                    sigma,
                    "--out",
                    str(tmp_path / f"{sigma}.csv"),
                ]
            )
            == 0
        )
    low, high = _poses(tmp_path / "0.1.csv"), _poses(tmp_path / "0.3.csv")
    ratio = np.array([json.loads(row["covariance_rad_m"]) for row in high]) / np.array(
        [json.loads(row["covariance_rad_m"]) for row in low]
    )
    np.testing.assert_allclose(ratio, 9.0, rtol=1e-9)
    np.testing.assert_array_equal(_xyz(high), _xyz(low))


@pytest.mark.slow
def test_locate_camera_chip_rate_and_fps_override_the_captures(small_capture_file, tmp_path, capsys):
    from vlcpose.io import load_capture
    from vlcpose.model.capture import camera_to_dict

    from ..conftest import SMALL_CAMERA

    assert main(["locate", str(small_capture_file), "--quiet", "--out", str(tmp_path / "own.csv")]) == 0
    own = _poses(tmp_path / "own.csv")
    # A camera file whose focal length is 5 % longer: the camera is placed farther from the
    # luminaire, 2 m above it, by about 5 % of that.
    longer = dict(camera_to_dict(SMALL_CAMERA), fx=1.05 * SMALL_CAMERA.fx, fy=1.05 * SMALL_CAMERA.fy)
    (tmp_path / "longer.json").write_text(json.dumps(longer))
    assert (
        main(
            [
                "locate",
                str(small_capture_file),
                "--quiet",
                "--camera",
                str(tmp_path / "longer.json"),
                "--out",
                str(tmp_path / "longer.csv"),
            ]
        )
        == 0
    )
    drop = _xyz(own)[:, 2] - _xyz(_poses(tmp_path / "longer.csv"))[:, 2]
    assert 0.08 < drop.mean() < 0.12
    # Half the frame rate with half the chip rate: the same chips per frame, so the same poses at
    # twice the times. Half the frame rate alone: no VLC frame decodes.
    assert (
        main(
            [
                "locate",
                str(small_capture_file),
                "--quiet",
                "--fps",
                "250",
                "--chip-rate",
                "100",
                "--out",
                str(tmp_path / "slow.csv"),
            ]
        )
        == 0
    )
    slow = _poses(tmp_path / "slow.csv")
    assert [row["frame"] for row in slow] == [row["frame"] for row in own]
    np.testing.assert_allclose([float(row["time_s"]) for row in slow], [int(row["frame"]) / 250 for row in own])
    np.testing.assert_array_equal(_xyz(slow), _xyz(own))
    capsys.readouterr()
    assert main(["locate", str(small_capture_file), "--quiet", "--fps", "250"]) == 2
    assert "no VLC frame decoded" in _error(capsys)
    assert main(["locate", str(small_capture_file), "--quiet", "--chip-rate", "150"]) == 2
    assert "at 150 chips/s" in _error(capsys)
    # A folder of PNGs without its sidecar: --camera, --chip-rate and --fps give what it lacks.
    save_capture(load_capture(small_capture_file), tmp_path / "frames")
    sidecar_path(tmp_path / "frames").unlink()
    (tmp_path / "camera.json").write_text(json.dumps(camera_to_dict(SMALL_CAMERA)))
    assert (
        main(
            [
                "locate",
                str(tmp_path / "frames"),
                "--quiet",
                "--camera",
                str(tmp_path / "camera.json"),
                "--chip-rate",
                "200",
                "--fps",
                "500",
                "--out",
                str(tmp_path / "folder.json"),
            ]
        )
        == 0
    )
    saved = json.loads((tmp_path / "folder.json").read_text())
    assert saved["luminaire_id"] == 5 and len(saved["poses"]) == len(own)
    np.testing.assert_allclose(
        saved["luminaire_m"], vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0)).vertices_world, atol=1e-9
    )
    np.testing.assert_array_equal(_xyz(saved["poses"]), _xyz(own))
    assert [p["time_s"] for p in saved["poses"]] == [float(row["time_s"]) for row in own]


# --- `render --beacons`'s flags, each measured on the photos and truth it writes (--portrait and
# --lamps: tests/cli/test_photos.py). ---


@pytest.fixture
def beacon_files(tmp_path):
    """The rig's site file and a 1600 x 1600 crop of the Luxapose phone's camera (fast photos)."""
    from vlcpose.model.capture import camera_to_dict
    from vlcpose.sim.photo import luxapose_rig

    rig, phone = luxapose_rig()
    camera = vlcpose.Camera(5620.0, 5620.0, 799.5, 799.5, 1600, 1600, row_time=phone.row_time)
    (tmp_path / "rig.json").write_text(json.dumps(rig.to_dict()))
    (tmp_path / "crop.json").write_text(json.dumps(camera_to_dict(camera)))
    return tmp_path, rig


def _render_beacons(tmp_path, out, *extra):
    assert (
        main(
            [
                "render",
                "--beacons",
                str(tmp_path / "rig.json"),
                "--camera",
                str(tmp_path / "crop.json"),
                "--out",
                str(tmp_path / out),
                "--seed",
                "5",
                *extra,
            ]
        )
        == 0
    )
    return json.loads((tmp_path / f"{out}.truth.json").read_text())["photos"]


def test_render_beacons_places_each_camera_as_distance_tilt_and_margin_say(beacon_files, capsys):
    tmp_path, rig = beacon_files
    truth = _render_beacons(
        tmp_path, "shots", "--photos", "3", "--distance", "2.9", "3.1", "--tilt", "6", "--margin", "90"
    )
    assert len(truth) == 3 and sorted(p.name for p in (tmp_path / "shots").iterdir()) == [
        "0000.jpg",
        "0001.jpg",
        "0002.jpg",
    ]
    ceiling = rig.beacon_positions[:, 2].mean()
    for photo in truth:
        axis = np.array(photo["rotation"])[:, 2]
        assert 2.9 <= ceiling - photo["position"][2] <= 3.1
        assert np.degrees(np.arccos(axis[2])) <= 6.0
        pixels = np.array([b["pixel"] for b in photo["beacons"] if b["in_view"]])
        assert len(pixels) == 5 and (pixels >= 90).all() and (pixels <= 1599 - 90).all()
    # The defaults (1.5-3.5 m, 20 degrees, 80 px) place the cameras elsewhere.
    default = _render_beacons(tmp_path, "default", "--photos", "3")
    assert any(np.degrees(np.arccos(np.array(p["rotation"])[2, 2])) > 6 for p in default)
    assert "wrote 3 photo(s) of 5 beacons, 1600 x 1600 px" in capsys.readouterr().out


def test_render_beacons_exposure_quality_colour_and_hot_pixels_change_the_photo(beacon_files):
    import cv2

    tmp_path, _ = beacon_files
    photos = {}
    for name, flags in (
        ("plain", []),
        ("long", ["--exposure", "0.00025"]),
        ("cold", ["--hot-pixels", "0"]),
        ("hot", ["--hot-pixels", "300"]),
        ("colour", ["--colour"]),
    ):
        _render_beacons(tmp_path, f"{name}.png", "--jpeg-quality", "0", *flags)
        photos[name] = cv2.imread(str(tmp_path / f"{name}.png"), cv2.IMREAD_UNCHANGED)

    def saturated(image):
        return int((image == 255).sum())

    # A hot pixel reads full scale: 20 by default, 300 asked, none (seed 5: 3303, 3582, 3283
    # pixels at 255; a hot pixel may fall on a saturated beacon's).
    assert saturated(photos["plain"]) - saturated(photos["cold"]) == 20
    assert 280 <= saturated(photos["hot"]) - saturated(photos["cold"]) <= 300
    # Four times the exposure: the beacons' bands saturate over 41 % more pixels (4664 / 3303).
    assert saturated(photos["long"]) > 1.25 * saturated(photos["plain"])
    assert photos["plain"].shape == (1600, 1600) and photos["colour"].shape == (1600, 1600, 3)
    # JPEG at quality 30 against 95: a ninth of the bytes (33 972 against 318 790, seed 5).
    _render_beacons(tmp_path, "q30.jpg", "--jpeg-quality", "30")
    _render_beacons(tmp_path, "q95.jpg", "--jpeg-quality", "95")
    assert (tmp_path / "q30.jpg").stat().st_size < 0.2 * (tmp_path / "q95.jpg").stat().st_size


@pytest.mark.slow
def test_render_mode_seed_and_seconds_make_the_capture_they_say(tmp_path, capsys):
    from vlcpose.io import load_capture

    for name, flags in (
        ("panel", ["--mode", "panel", "--seed", "3", "--seconds", "1.5"]),
        ("leds", ["--seed", "3"]),
        ("reseeded", ["--seed", "4"]),
    ):
        assert main(["render", "--out", str(tmp_path / f"{name}.npz"), "--quiet", *flags]) == 0
    panel, leds, reseeded = (load_capture(tmp_path / f"{n}.npz") for n in ("panel", "leds", "reseeded"))
    assert panel.frames.shape == (2250, 60, 1920) and leds.frames.shape == (2100, 60, 1920)
    # The key frame of a panel is a bright quadrilateral; of the four-LED array, four spots
    # (seed 3: 140 248 and 40 pixels above 30 % of full scale).
    assert (panel.key_frame > 0.3 * 255).sum() > 1000 * (leds.key_frame > 0.3 * 255).sum()
    # Another seed: the same scene, other sensor noise and another phase of the transmitter.
    assert np.array_equal(leds.truth.position, reseeded.truth.position)
    assert (leds.frames != reseeded.frames).mean() > 0.5
    assert main(["locate", str(tmp_path / "panel.npz"), "--quiet", "--out", str(tmp_path / "panel.csv")]) == 0
    rows = _poses(tmp_path / "panel.csv")
    assert {row["status"] for row in rows} == {"ok"}
    assert np.abs(_xyz(rows) - panel.truth.position[0]).max() < 0.005
    capsys.readouterr()


def test_track_streams_the_capture_and_filters_the_poses_locate_gives(small_capture_file, tmp_path, monkeypatch):
    capture = vlcpose.io.load_capture(small_capture_file)
    located = vlcpose.locate(capture, sigma_px=0.1)  # --sigma-px's default
    expected = vlcpose.track(located.times, located.result, measured=located.measured)
    # The command reads the file frame by frame (its memory that of a window): loading the whole
    # capture is what it must not do.
    monkeypatch.setattr(vlcpose.model.capture.Capture, "load", classmethod(lambda *_: pytest.fail("loaded whole")))
    poses = tmp_path / "tracked.csv"
    assert main(["locate", str(small_capture_file), "--quiet", "--track", "--out", str(poses)]) == 0
    with open(poses, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(row["frame"]) for row in rows] == located.frame_indices.tolist()
    assert located.ok.mean() > 0.9
    filtered = np.array([[float(row[f"filtered_{axis}_m"]) for axis in "xyz"] for row in rows])
    np.testing.assert_allclose(filtered, expected.poses.position, atol=1e-9)
    assert [row["filtered_status"] for row in rows] == [str(s) for s in expected.status]
