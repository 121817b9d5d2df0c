"""Several luminaires in view (issue 28): the site renderer, the every-panel detector, tracking
and decoding each transmitter on its own, one pose from all of them, and the bound of a point set."""

import csv
import functools
import json

import numpy as np
import pytest

import vlcpose
from vlcpose.cli.commands import main
from vlcpose.errors import CaptureError
from vlcpose.estimation.bounds import crlb_points
from vlcpose.locating import ceiling
from vlcpose.model.capture import read_npz_header
from vlcpose.model.site import SiteError
from vlcpose.sim import look_at
from vlcpose.sim.ceiling import ceiling_scenes, grid_site, luminaires_in_view
from vlcpose.sim.site_render import render_site
from vlcpose.vision import luminaires
from vlcpose.vision.luminaires import detect_led_arrays, detect_luminaires, detect_panels
from vlcpose.vlc import FRAME_CHIPS

CAMERA = vlcpose.Camera(200.0, 200.0, 79.5, 59.5, 160, 120)
FPS, CHIP_RATE = 1500.0, 600.0  # 2.5 frames a chip: a VLC frame in 0.69 s
PERIOD = FRAME_CHIPS / CHIP_RATE
# Two panels 1.2 m apart with ids that are not in sequence, seen together from below.
TWO = vlcpose.Site(
    [
        (7, vlcpose.Luminaire.rectangle(0.6, 0.6, (2.5, 2.5, 3.0))),
        (1234, vlcpose.Luminaire.rectangle(0.6, 0.6, (2.5, 3.7, 3.0))),
    ]
)
# TWO's places, 1234 now a four-LED array (its transmitter the LED at P1).
MIXED = vlcpose.Site(TWO.luminaires, kinds={1234: "leds"})
# Looking straight up, `look_at` turns the image's u along world Y: the two panels side by side.
BELOW = np.array([2.5, 3.1, 0.4])


def _up(position, roll=0.1, tilt=(0.0, 0.0)):
    position = np.asarray(position, float)
    axis = np.array([tilt[0], tilt[1], 1.0])
    return vlcpose.Pose(look_at(position[None], (position + axis)[None], np.array([roll]))[0], position)


@functools.cache
def _two_capture(seconds=0.75):
    """TWO from BELOW, both frames starting early and overlapping in time (10 ms apart)."""
    times = np.arange(int(seconds * FPS)) / FPS
    return render_site(
        CAMERA,
        TWO,
        _up(BELOW),
        times,
        CHIP_RATE,
        rates=[CHIP_RATE * 1.015, CHIP_RATE * 0.985],
        starts=[0.01, 0.02],
        seed=5,
    )


def test_the_scene_sees_both_panels_whole():
    view, _ = luminaires_in_view(CAMERA, TWO, _up(BELOW))
    assert view.all()


def test_two_luminaires_with_their_own_ids_give_one_pose_from_both():
    rendered = _two_capture()
    located = ceiling.locate_site(rendered.capture)
    ids = sorted(t.luminaire_id for t in located.tracks if t.status == ceiling.USED)
    assert ids == [7, 1234]
    both = [k for k, used in enumerate(located.used) if used == (7, 1234)]
    assert both, located.used[:3]
    truth = rendered.capture.truth.position[located.frame_indices[both]]
    error = np.linalg.norm(located.result.pose.position[both] - truth, axis=1)
    assert located.ok[both].all()
    assert error.max() < 0.01, error.max()
    # Each luminaire was used from its own first decode on, not before.
    decoded = {t.luminaire_id: t.decoded_at for t in located.tracks}
    for k, used in enumerate(located.used):
        for i in used:
            assert located.times[k] >= decoded[i]
    assert located.times[0] == pytest.approx(min(decoded.values()), abs=1 / FPS)


def test_two_transmitters_whose_frames_overlap_in_time_both_decode():
    rendered = _two_capture()
    located = ceiling.locate_site(rendered.capture)
    packets = {t.luminaire_id: t.packets[0] for t in located.tracks if t.packets}
    spans = {i: (p.time, p.time + PERIOD) for i, p in packets.items()}
    assert set(spans) == {7, 1234}
    assert max(s[0] for s in spans.values()) < min(s[1] for s in spans.values())  # they overlap
    for index, i in enumerate(rendered.ids):
        assert packets[i].time == pytest.approx(rendered.starts[index], abs=2 / FPS)
        np.testing.assert_allclose(packets[i].luminaire.vertices_world, TWO.luminaires[i].vertices_world, atol=1e-3)


def test_a_decoded_id_not_in_the_site_is_left_out_with_a_status():
    rendered = _two_capture()
    only_seven = vlcpose.Site([(7, TWO.luminaires[7])])
    located = ceiling.locate_site(rendered.capture, site=only_seven)
    status = {t.luminaire_id: t.status for t in located.tracks}
    assert status == {7: ceiling.USED, 1234: ceiling.NOT_IN_SITE}
    assert all(1234 not in used for used in located.used)
    # With no luminaire the site knows, no frame gets a pose: a status says why.
    stranger = vlcpose.Site([(99, TWO.luminaires[7])])
    located = ceiling.locate_site(rendered.capture, site=stranger)
    assert not located.result.ok.any()
    assert set(located.status) == {ceiling.UNKNOWN_LUMINAIRE}
    assert np.isnan(located.result.pose.position).all()


def test_a_luminaire_whose_vertices_disagree_with_the_site_is_not_used():
    rendered = _two_capture()
    moved = vlcpose.Site([(7, TWO.luminaires[7]), (1234, vlcpose.Luminaire.rectangle(0.6, 0.6, (2.5, 3.75, 3.0)))])
    located = ceiling.locate_site(rendered.capture, site=moved)
    assert {t.luminaire_id: t.status for t in located.tracks}[1234] == ceiling.DISAGREES
    assert all(used == (7,) for used in located.used)


def test_a_panel_cut_by_the_image_border_has_its_corners_recovered():
    # Table II's camera under the grid, turned so that a panel's corner pokes out of the image.
    site, camera = grid_site(), vlcpose.sim.table2_camera()
    pose = _up((3.1, 2.9, 0.6), roll=0.3, tilt=(0.05, 0.0))
    frame = render_site(camera, site, pose, np.zeros(1), CHIP_RATE, seed=2).capture.frames[0]
    _, pixels = luminaires_in_view(camera, site, pose, margin_px=-np.inf)
    truth = pixels[0].reshape(-1, 4, 2)
    panels = detect_panels(frame)
    assert len(panels) >= 3
    outside = 0
    for panel in panels:
        known = np.isfinite(panel.corners[:, 0])
        assert known.sum() >= 1
        # The luminaire whose corners these are: the nearest truth, corner by corner.
        distance = np.linalg.norm(truth[:, None, :, :] - panel.corners[None, known, None, :], axis=-1).min(axis=2)
        nearest = int(np.argmin(distance.max(axis=1)))
        assert distance[nearest].max() < 0.3, (nearest, distance[nearest])
        off = (panel.corners[known] < 0).any(axis=1) | (panel.corners[known] > (639, 479)).any(axis=1)
        outside += int(off.sum())
        assert panel.recovered[known][off].all()
    assert outside >= 1  # the scene holds a corner outside the image, recovered from its lines


def test_a_panel_cut_by_the_border_is_used_once_decoded():
    # The panel at y = 3.7 m reaches past the image border; its transmitter (P1, at its -X -Y
    # corner) stays in view.
    pose = _up((2.5, 2.75, 0.4), roll=0.0)
    view, pixels = luminaires_in_view(CAMERA, TWO, pose)
    assert view.tolist() == [[True, False]]
    assert np.all((pixels[0, 4] > 3) & (pixels[0, 4] < (156, 116)))
    times = np.arange(int(0.75 * FPS)) / FPS
    rendered = render_site(CAMERA, TWO, pose, times, CHIP_RATE, starts=[0.02, 0.01], seed=6)
    located = ceiling.locate_site(rendered.capture)
    assert located.used[-1] == (7, 1234)
    error = np.linalg.norm(located.result.pose.position[-1] - pose.position)
    assert located.ok[-1] and error < 0.01, error


def test_a_luminaire_leaving_and_reentering_the_view_is_decoded_again():
    # The camera turns (over a tenth of a second, held still within each window of 16 frames) so
    # that 1234 leaves the view for about half a second, then turns back.
    times = np.arange(int(2.15 * FPS)) / FPS
    window_times = (np.arange(times.size) // ceiling.WINDOW) * ceiling.WINDOW / FPS
    turn = np.clip((window_times - 0.70) / 0.1, 0, 1) * np.clip((1.35 - window_times) / 0.1, 0, 1)
    positions = np.broadcast_to(BELOW, (times.size, 3))
    axes = np.column_stack((np.zeros(times.size), -0.45 * turn, np.ones(times.size)))
    poses = vlcpose.Pose(look_at(positions, positions + axes, np.full(times.size, 0.1)), positions.copy())
    view, pixels = luminaires_in_view(CAMERA, TWO, poses)
    corners = pixels[:, 4:]
    away = ~((corners >= 0) & (corners < (160, 120))).all(axis=-1).any(axis=1)  # no corner of 1234 in the image
    assert view[:, 0].all() and away.any()
    rendered = render_site(
        CAMERA, TWO, poses, times, CHIP_RATE, rates=[CHIP_RATE, CHIP_RATE], starts=[0.05, 0.02], seed=7
    )
    located = ceiling.locate_site(rendered.capture)
    assert [t.luminaire_id for t in located.tracks].count(7) == 1
    tracks = [t for t in located.tracks if t.luminaire_id == 1234]
    assert len(tracks) == 2, [(t.luminaire_id, t.status, t.windows[:2]) for t in located.tracks]
    first, again = tracks
    left, back = times[np.flatnonzero(away)[[0, -1]]]
    assert first.decoded_at < left < back < again.decoded_at
    used = dict(zip(located.frame_indices, located.used))
    gone = [k for k in located.frame_indices if away[k]]
    waiting = [k for k in located.frame_indices if back < times[k] < again.decoded_at]
    after = [k for k in located.frame_indices if times[k] >= again.decoded_at]
    assert gone and waiting and after
    assert all(used[k] == (7,) for k in gone + waiting)
    assert all(used[k] == (7, 1234) for k in after)
    # Before 7 decodes, 1234 alone is turning out of view: once under three of its corners are
    # seen, those frames have no pose ("degenerate"), never a wrong one.
    with_seven = np.array([7 in u for u in located.used])
    assert located.ok[with_seven].all()
    assert set(located.status[~with_seven]) <= {"ok", "degenerate"}
    error = np.linalg.norm(located.result.pose.position - poses.position[located.frame_indices], axis=1)
    assert error[located.ok].max() < 0.02, error[located.ok].max()


def test_a_capture_with_no_decodable_frame_is_refused_by_name():
    times = np.arange(int(0.3 * FPS)) / FPS  # shorter than one VLC frame
    rendered = render_site(CAMERA, TWO, _up(BELOW), times, CHIP_RATE, seed=8)
    with pytest.raises(CaptureError, match="no VLC frame decoded from its 2 luminaire"):
        ceiling.locate_site(rendered.capture)


def test_bad_arguments_are_named():
    capture = _two_capture().capture
    with pytest.raises(vlcpose.VlcposeError, match="window"):
        ceiling.locate_site(capture, window=2)
    with pytest.raises(vlcpose.VlcposeError, match="site"):
        ceiling.locate_site(capture, site={"luminaires": []})
    with pytest.raises(vlcpose.VlcposeError, match="site"):
        render_site(
            CAMERA,
            vlcpose.Site(beacon_frequencies=[2000.0], beacon_positions=[[0, 0, 3]]),
            _up(BELOW),
            np.zeros(1),
            CHIP_RATE,
        )


def test_the_bound_of_a_luminaires_corners_is_vlcpose_crlb():
    scenes = vlcpose.sim.random_scenes(20, seed=11)
    bound = crlb_points(scenes.camera, scenes.luminaire.vertices_world, scenes.poses, 0.7)
    np.testing.assert_allclose(
        bound, vlcpose.crlb(scenes.camera, scenes.luminaire, scenes.poses, 0.7), rtol=1e-6, atol=1e-14
    )
    distorted = vlcpose.Camera(800, 790, 330, 235, 640, 480, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    np.testing.assert_allclose(
        crlb_points(distorted, scenes.luminaire.vertices_world, scenes.poses, 0.7),
        vlcpose.crlb(distorted, scenes.luminaire, scenes.poses, 0.7),
        rtol=1e-4,
        atol=1e-14,
    )


@pytest.mark.parametrize("seed", [21, 22])
def test_more_luminaires_in_view_shrink_the_error_to_their_bound(seed):
    rms, bounds = [], []
    for k in (1, 2, 4):
        made = ceiling_scenes(600, in_view=k, seed=seed + k)
        rng = np.random.default_rng(seed)
        noisy = made.pixels + rng.normal(0, 0.5, made.pixels.shape)
        result = vlcpose.solve_points(noisy, made.camera, made.world, sigma_px=0.5)
        bound = crlb_points(made.camera, made.world, made.poses, 0.5, np.repeat(made.in_view, 4, axis=1))
        error = np.linalg.norm(result.pose.position - made.poses.position, axis=1)[result.ok]
        rms.append(np.sqrt(np.mean(error**2)))
        bounds.append(np.sqrt(np.mean(np.trace(bound[result.ok][:, 3:, 3:], axis1=1, axis2=2))))
        assert result.ok.mean() > 0.95, (seed, k, np.unique(result.status, return_counts=True))
    assert rms[0] > rms[1] > rms[2], (seed, rms)
    # 600 scenes each: the RMS error is 0.95-1.04 of its bound over seeds 21-30 and 1, 2, 4 in
    # view (seed 21: 1.014, 0.993, 0.954; seed 22: 1.017, 1.021, 0.996): 8 % holds them all and
    # fails a 10 % change.
    np.testing.assert_allclose(rms, bounds, rtol=0.08, err_msg=f"seed {seed}")


def _render_site_on_the_command_line(tmp_path, site_value, name, *extra):
    """`vlcpose render --site` of `site_value` written to tmp_path/name, by a small camera below
    it (extra: more flags): (the site file, the capture, the truth its sidecar holds)."""
    site = tmp_path / name
    site.write_text(json.dumps(site_value.to_dict()))
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"fx": 200, "fy": 200, "cx": 79.5, "cy": 59.5, "width": 160, "height": 120}))
    out = tmp_path / "cap.npz"
    assert (
        main(
            [
                "render",
                "--site",
                str(site),
                "--camera",
                str(camera),
                "--position",
                *map(str, BELOW),
                "--out",
                str(out),
                "--quiet",
                *extra,
            ]
        )
        == 0
    )
    return site, out, json.loads((tmp_path / "cap.npz.json").read_text())["site_render"]


def test_render_site_then_locate_on_the_command_line(tmp_path, capsys):
    site, out, truth = _render_site_on_the_command_line(tmp_path, TWO, "grid.yaml")
    assert truth["ids"] == [7, 1234] and all(abs(r / CHIP_RATE - 1) <= 0.02 for r in truth["rates"])
    capsys.readouterr()
    poses = tmp_path / "poses.csv"
    assert main(["locate", str(out), "--quiet", "--out", str(poses)]) == 0
    printed = capsys.readouterr().out
    assert "luminaire 7: used" in printed and "luminaire 1234: used" in printed
    with open(poses, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert rows[-1]["luminaire_ids"] == "[7, 1234]"
    # The camera is where --position put it and looks up as render sets it: the poses from both
    # panels lie within 4 standard deviations of it, and --camera's 160 x 120 px image holds them.
    both = [row for row in rows if row["luminaire_ids"] == "[7, 1234]" and row["ok"] == "True"]
    assert len(both) > 50
    for row in both:
        sigma = np.sqrt(np.diag(json.loads(row["covariance_rad_m"]))[3:])
        assert (np.abs([float(row[f"{axis}_m"]) for axis in "xyz"] - BELOW) < 4 * sigma + 1e-3).all(), row["frame"]
    head = read_npz_header(out)
    assert head.frame_shape[1] == 160 and head.key_frame.shape == (120, 160)


@pytest.mark.slow
def test_track_filters_a_site_captures_poses_each_measurement_once_and_smooth_changes_them(tmp_path, capsys):
    _, out, _ = _render_site_on_the_command_line(tmp_path, TWO, "grid.yaml")
    located = ceiling.locate_site(vlcpose.io.load_capture(out))
    measured = located.measured
    # A region of interest is one window: a measurement where the set of luminaires changes.
    changes = 1 + sum(a != b for a, b in zip(located.used, located.used[1:]))
    assert measured.sum() == changes and 1 < changes < measured.size
    columns = {}
    for flags in ([], ["--smooth"]):
        poses = tmp_path / f"poses{len(flags)}.csv"
        assert main(["locate", str(out), "--quiet", "--track", *flags, "--out", str(poses)]) == 0
        with open(poses, newline="") as handle:
            rows = list(csv.DictReader(handle))
        assert "luminaire_ids" in rows[0] and "filtered_covariance_rad_m" in rows[0]
        assert {row["filtered_status"] for row in rows} <= set(vlcpose.status.TRACK)
        columns[bool(flags)] = np.array([float(row["filtered_x_m"]) for row in rows])
    # Frames with a pose: the filter's estimate of the first one is its measurement, the
    # smoother's is not (it has seen the later frames).
    first = int(np.flatnonzero(located.ok)[0])
    assert columns[False][first] == pytest.approx(located.result.pose.position[first, 0], abs=1e-9)
    assert columns[True][first] != pytest.approx(columns[False][first], abs=1e-9)
    assert "filtered from" in capsys.readouterr().out


@pytest.mark.slow
def test_render_site_clock_error_bounds_each_transmitters_rate(tmp_path, capsys):
    _, _, exact = _render_site_on_the_command_line(tmp_path, TWO, "grid.yaml", "--clock-error", "0")
    assert exact["rates"] == [CHIP_RATE, CHIP_RATE] and "within 0 % of it" in capsys.readouterr().out
    # Seed 1's draws within +-20 %: 0.5 % and 18.0 % off the chip rate (seeds 1-5: the larger 9.5-18.0 %).
    _, _, loose = _render_site_on_the_command_line(tmp_path, TWO, "grid.yaml", "--clock-error", "0.2")
    errors = np.abs(np.array(loose["rates"]) / CHIP_RATE - 1)
    assert (errors <= 0.2).all() and errors.max() > 0.09


@pytest.mark.slow
def test_render_site_full_frames_are_whole_frames_at_165_fps(tmp_path, capsys):
    _, out, truth = _render_site_on_the_command_line(tmp_path, TWO, "grid.yaml", "--full-frames")
    head = read_npz_header(out)
    assert head.frame_shape == (120, 160) and head.key_frame is None
    np.testing.assert_allclose(np.diff(head.times), 1 / 165.0)
    assert all(abs(rate / 66.0 - 1) <= 0.02 for rate in truth["rates"])
    assert "at 165 fps" in capsys.readouterr().out


def test_render_flags_that_need_a_site_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["render", "--position", "1", "2", "0.5", "--out", str(tmp_path / "a.npz")])
    assert "--position: only with --site" in capsys.readouterr().err


def test_a_site_capture_too_short_to_decode_is_refused_naming_seconds(tmp_path, capsys):
    site = tmp_path / "two.json"
    site.write_text(json.dumps(TWO.to_dict()))
    assert main(["render", "--site", str(site), "--seconds", "0.5", "--out", str(tmp_path / "a.npz")]) == 2
    error = capsys.readouterr().err
    assert "--seconds must be at least 1.5" in error and not (tmp_path / "a.npz").exists()


def test_a_site_names_a_panel_whose_transmitter_is_out_of_view():
    # 1234 numbered from its +X +Y corner: seen from here its transmitter lies past the border,
    # two of its corners in view; 7 is whole and decodes.
    far = vlcpose.Luminaire(TWO.luminaires[1234].vertices_world[[2, 3, 0, 1]])
    site = vlcpose.Site([(7, TWO.luminaires[7]), (1234, far)])
    pose = _up((2.5, 2.9, 0.4))
    _, pixels = luminaires_in_view(CAMERA, site, pose, margin_px=-np.inf)
    inside = ((pixels[0] >= 3) & (pixels[0] < (156, 116))).all(axis=1)
    assert inside[:4].all() and not inside[4] and inside[4:].sum() == 2
    times = np.arange(int(0.75 * FPS)) / FPS
    rendered = render_site(CAMERA, site, pose, times, CHIP_RATE, starts=[0.02, 0.01], seed=9)
    alone = ceiling.locate_site(rendered.capture)
    assert {t.luminaire_id for t in alone.tracks} == {7, None}
    assert set(alone.used) == {(7,)}
    named = ceiling.locate_site(rendered.capture, site=site)
    track = [t for t in named.tracks if t.luminaire_id == 1234]
    assert len(track) == 1 and track[0].status == ceiling.IDENTIFIED
    assert set(named.used) == {(7, 1234)}
    error = np.linalg.norm(named.result.pose.position - pose.position, axis=1)
    single = np.linalg.norm(alone.result.pose.position - pose.position, axis=1)
    assert named.ok.all() and error.max() < 0.01, error.max()
    # Its two corners add information: the reported uncertainty shrinks.
    assert np.trace(named.result.covariance[-1][3:, 3:]) < np.trace(alone.result.covariance[-1][3:, 3:])
    assert single.max() < 0.02


@functools.cache
def _mixed_capture():
    """MIXED from BELOW: a panel and a four-LED array, their frames overlapping in time."""
    times = np.arange(int(0.75 * FPS)) / FPS
    return render_site(
        CAMERA,
        MIXED,
        _up(BELOW),
        times,
        CHIP_RATE,
        rates=[CHIP_RATE * 1.015, CHIP_RATE * 0.985],
        starts=[0.01, 0.02],
        seed=5,
    )


def test_a_four_led_array_is_found_beside_a_panel_at_its_leds():
    rendered = _mixed_capture()
    image = rendered.capture.frames[: ceiling.WINDOW].max(axis=0)
    _, pixels = luminaires_in_view(CAMERA, MIXED, _up(BELOW))
    truth = pixels[0].reshape(-1, 4, 2)
    found = detect_luminaires(image)
    assert [f.kind for f in found] == ["panel", "leds"]
    array = found[1]
    assert not array.recovered.any()
    # Its corners are the LEDs' centroids, in the image's cyclic order from some LED.
    shifts = [
        np.linalg.norm(np.roll(array.corners, -s, axis=0)[order] - truth[1], axis=1).max()
        for s in range(4)
        for order in (np.arange(4), (-np.arange(4)) % 4)
    ]
    assert min(shifts) < 0.3, shifts
    # The panel detector alone does not take the LEDs for panels.
    assert [p.kind for p in detect_panels(image)] == ["panel"]


def test_a_site_of_a_panel_and_a_four_led_array_gives_one_pose_from_both():
    rendered = _mixed_capture()
    pose = _up(BELOW)
    for site in (None, MIXED):
        located = ceiling.locate_site(rendered.capture, site=site)
        kinds = {t.luminaire_id: (t.kind, t.status) for t in located.tracks}
        assert kinds == {7: ("panel", ceiling.USED), 1234: ("leds", ceiling.USED)}, kinds
        both = [k for k, used in enumerate(located.used) if used == (7, 1234)]
        assert both and located.ok.all()
        error = np.linalg.norm(located.result.pose.position - pose.position, axis=1)
        assert error.max() < 0.01, error.max()
        decoded = {t.luminaire_id: t.decoded_at for t in located.tracks}
        for k, used in enumerate(located.used):
            assert set(used) == {i for i, at in decoded.items() if located.times[k] >= at}
    # The array's corners add to the panel's: the reported uncertainty shrinks once it is used.
    first = located.used.index((7, 1234))
    assert np.trace(located.result.covariance[first][3:, 3:]) < np.trace(located.result.covariance[0][3:, 3:])


def test_a_luminaire_seen_as_another_kind_than_the_sites_is_not_used():
    # TWO holds 1234 as a panel: the array that sends its id is not that luminaire.
    located = ceiling.locate_site(_mixed_capture().capture, site=TWO)
    status = {t.luminaire_id: t.status for t in located.tracks}
    assert status == {7: ceiling.USED, 1234: ceiling.DISAGREES}
    assert all(used == (7,) for used in located.used) and located.ok.all()


def _window_image(site):
    """The brightest image of one window from BELOW: every transmitter on in some frame of it."""
    times = np.arange(ceiling.WINDOW) / FPS
    return render_site(CAMERA, site, _up(BELOW), times, CHIP_RATE, seed=3).capture.frames.max(axis=0)


def test_four_led_arrays_closer_than_their_diagonal_are_not_grouped():
    # Two arrays 0.6 m wide (0.85 m across) with a 0.6 m gap: four LEDs across the gap make a
    # square too, so no grouping is safe and none is made.
    crowded = vlcpose.Site(TWO.luminaires, kinds={7: "leds", 1234: "leds"})
    image = _window_image(crowded)
    gray = image.astype(float)
    background, bright = np.median(gray), gray.max()
    assert luminaires._led_blobs(image, background, bright, 150.0).shape == (8, 2)  # every LED is seen
    assert detect_led_arrays(image) == []
    # Arrays 0.4 m wide (0.57 m across) at the same centres, 0.8 m apart: both are found.
    small = [(i, vlcpose.Luminaire.rectangle(0.4, 0.4, lum.center)) for i, lum in TWO.luminaires.items()]
    apart = vlcpose.Site(small, kinds={7: "leds", 1234: "leds"})
    _, pixels = luminaires_in_view(CAMERA, apart, _up(BELOW))
    found = detect_led_arrays(_window_image(apart))
    assert len(found) == 2
    for array, truth in zip(sorted(found, key=lambda a: a.centre[0]), pixels[0].reshape(2, 4, 2)):
        np.testing.assert_allclose(array.centre, truth.mean(axis=0), atol=0.3)


def test_a_site_files_luminaire_kind_is_read_checked_and_written_back(tmp_path):
    entries = MIXED.to_dict()["luminaires"]
    assert "kind" not in entries[0] and entries[1]["kind"] == "leds"  # a panel's entry as before kinds
    path = tmp_path / "mixed.json"
    path.write_text(json.dumps(MIXED.to_dict()))
    assert vlcpose.Site.load(path) == MIXED and vlcpose.Site.load(path) != TWO
    assert dict(TWO.kinds) == {7: "panel", 1234: "panel"}
    entries[1]["kind"] = "led"
    with pytest.raises(SiteError, match=r"luminaires\[1\]: kind must be 'panel' or 'leds', got 'led'"):
        vlcpose.Site.from_dict({"luminaires": entries})
    with pytest.raises(SiteError, match=r"kinds\[8\]: no luminaire"):
        vlcpose.Site(TWO.luminaires, kinds={8: "leds"})


def test_a_site_file_with_a_four_led_array_renders_and_locates_on_the_command_line(tmp_path, capsys):
    site, out, truth = _render_site_on_the_command_line(tmp_path, MIXED, "mixed.json")
    assert vlcpose.Site.from_dict(truth["site"]) == MIXED
    capsys.readouterr()
    assert main(["locate", str(out), "--quiet", "--site", str(site), "--out", str(tmp_path / "poses.csv")]) == 0
    printed = capsys.readouterr().out
    assert "luminaire 7: used" in printed and "luminaire 1234: used" in printed
    with open(tmp_path / "poses.csv", newline="") as handle:
        both = [row for row in csv.DictReader(handle) if row["luminaire_ids"] == "[7, 1234]" and row["ok"] == "True"]
    # The array's LEDs and the panel's corners together place the camera where --position put it.
    assert len(both) > 50
    for row in both:
        sigma = np.sqrt(np.diag(json.loads(row["covariance_rad_m"]))[3:])
        assert (np.abs([float(row[f"{axis}_m"]) for axis in "xyz"] - BELOW) < 4 * sigma + 1e-3).all(), row["frame"]


def test_a_sites_map_error_widens_the_poses_error_bars_by_its_projection():
    """TWO with a 5 mm map error: each frame's pose weighs its corners at their pixel noise
    with 5 mm projected through the pose (0.4 px at 2.6 m for this 200 px focal length, against
    corners of 0.1 px): the position's sd grows, and the poses stay ok."""
    rendered = _two_capture()
    exact = ceiling.locate_site(rendered.capture, site=TWO, sigma_px=0.1)
    known = ceiling.locate_site(rendered.capture, site=TWO.with_position_sigma(0.005), sigma_px=0.1)
    both = [k for k, used in enumerate(known.used) if used == (7, 1234)]
    assert both and known.ok[both].all()
    spread = [np.sqrt(np.trace(r.result.covariance[both][:, 3:, 3:], axis1=1, axis2=2)) for r in (exact, known)]
    assert np.all(spread[1] > 2 * spread[0]), (spread[1] / spread[0]).min()


def _t_factor(result, seen):
    """(sigma_hat / 0.1)^2 nu / (nu - 2) of each result's fit (estimation/residual_noise.py)."""
    dof = 2 * seen - 6
    return seen * result.reprojection_rms**2 / dof / 0.1**2 * dof / (dof - 2)


def test_several_luminaires_covariance_is_at_the_noise_their_residuals_show_unless_asked():
    rendered = _two_capture()
    own = vlcpose.locate(rendered.capture, site=TWO, sigma_px=0.1)
    given = vlcpose.locate(rendered.capture, site=TWO, sigma_px=0.1, points_noise="sigma_px")
    both = [k for k, used in enumerate(own.used) if used == (7, 1234)]
    assert both and own.ok[both].all()
    np.testing.assert_array_equal(own.result.pose.position, given.result.pose.position)
    factor = _t_factor(own.result, 8)[both]
    # The rendered corners' noise is a fraction of 0.1 px: the factor is far from 1.
    assert np.all(factor < 0.5), factor.max()
    np.testing.assert_allclose(own.result.covariance[both], given.result.covariance[both] * factor[:, None, None])
    alone = [k for k, used in enumerate(own.used) if len(used) == 1]
    np.testing.assert_array_equal(own.result.covariance[alone], given.result.covariance[alone])
    with pytest.raises(CaptureError, match="points_noise= must be one of"):
        vlcpose.locate(rendered.capture, site=TWO, points_noise="given")


@pytest.mark.slow
def test_locate_points_noise_states_the_covariance_at_sigma_px_on_the_command_line(tmp_path, capsys):
    capture, site = tmp_path / "two.npz", tmp_path / "two.json"
    _two_capture().capture.save(capture)
    site.write_text(json.dumps(TWO.to_dict()))
    rows = {}
    for noise in ("residuals", "sigma_px"):
        poses = tmp_path / f"{noise}.csv"
        assert (
            main(["locate", str(capture), "--site", str(site), "--quiet", "--out", str(poses), "--points-noise", noise])
            == 0
        )
        with open(poses, newline="") as handle:
            rows[noise] = [r for r in csv.DictReader(handle) if r["luminaire_ids"] == "[7, 1234]"]
    assert len(rows["residuals"]) == len(rows["sigma_px"]) > 20
    for own, given in zip(rows["residuals"], rows["sigma_px"]):
        ratio = np.trace(json.loads(own["covariance_rad_m"])) / np.trace(json.loads(given["covariance_rad_m"]))
        assert ratio < 0.5, own["frame"]
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["locate", str(capture), "--points-noise", "given"])
    assert "--points-noise: invalid choice: 'given'" in capsys.readouterr().err
