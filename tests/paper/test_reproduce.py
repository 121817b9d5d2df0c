"""`vlcpose reproduce` (reproduce.py) and the Section VI scenarios (sim/paper.py)."""

import csv

import numpy as np
import pytest

import vlcpose
from vlcpose.cli.commands import main
from vlcpose.paper.fig10 import experiment
from vlcpose.paper.reproduce import simulate_point
from vlcpose.sim import random_scenes
from vlcpose.sim.paper import experiment_scenes, occluded_observation
from vlcpose.vision.lines import fit_line


def test_points_at_fixed_seeds_match_the_paper_within_bands():
    level = simulate_point(0.40, 0.0, 2.0, runs=1000, seed=7)
    tilted = simulate_point(0.40, 40.0, 2.0, runs=1000, seed=8)
    # Fig. 3(a): basic V-P4L about 5 cm (2D) and 10 cm (3D) at tilt 0; about 98 and 135 cm at 40.
    assert 4.0 < level["V-P4L-SH 2D"].position_cm < 9.0
    assert 6.5 < level["V-P4L-SH 3D"].position_cm < 13.0
    assert 80.0 < tilted["V-P4L-SH 2D"].position_cm < 160.0
    assert tilted["V-P4L-SH 3D"].position_cm > tilted["V-P4L-SH 2D"].position_cm
    # V-P4L-DH stays near the level figure where basic V-P4L collapses.
    assert tilted["V-P4L-DH 3D"].position_cm < 30.0
    # The baselines: P4L hurt by wrong correspondences, eCA-RSSR by the channel model.
    assert level["P4L"].position_cm > 2 * level["V-P4L-SH 3D"].position_cm
    assert level["eCA-RSSR"].position_cm > 3 * level["V-P4L-SH 3D"].position_cm
    assert max(level["V-P4L-SH 3D"].orientation_deg) < 4.0


def test_same_seed_same_numbers():
    a = simulate_point(0.40, 20.0, 2.0, runs=200, seed=9, occluded=True)
    b = simulate_point(0.40, 20.0, 2.0, runs=200, seed=9, occluded=True)
    np.testing.assert_equal({k: vars(v) for k, v in a.items()}, {k: vars(v) for k, v in b.items()})
    c = simulate_point(0.40, 20.0, 2.0, runs=200, seed=10, occluded=True)
    assert a["V-P4L-DH 3D"].position_cm != c["V-P4L-DH 3D"].position_cm


def test_occlusion_recovers_p2_exactly_without_noise():
    s = random_scenes(200, seed=11)
    points, lines = occluded_observation(s, 0.0, 20, seed=1)
    assert np.isnan(points[:, 1]).all()
    result = vlcpose.solve(points, s.camera, s.luminaire, method="vp4l", edge_lines=lines)
    np.testing.assert_allclose(result.points, s.pixels, atol=1e-9)


def test_fit_line_is_total_least_squares():
    t = np.linspace(0, 1, 50)
    points = np.column_stack((10 + 3 * t, 5 - 4 * t))[None]
    a, b, c = fit_line(points)[0]
    assert np.allclose(a * points[0, :, 0] + b * points[0, :, 1] + c, 0, atol=1e-12)
    assert np.isclose(a * a + b * b, 1.0)


def test_experiment_sees_all_leds_and_matches_fig_10_band():
    for tilted in (False, True):
        s = experiment_scenes(tilted, 20, seed=12)
        assert np.all((s.pixels >= 0) & (s.pixels <= (1919, 1199)))
    data = experiment(50, seed=13)
    # Fig. 10: 2.73 cm (same height) and 2.95 cm (different heights) mean position error.
    for case in ("same height", "different heights"):
        assert 1.0 < data[case]["errors"].mean() < 5.0, case


def test_reproduce_command_writes_every_file(tmp_path, capsys):
    assert main(["reproduce", "fig3a", "fig10", "--runs", "30", "--out", str(tmp_path)]) == 0
    for name in ("fig3a", "fig10"):
        for ext in ("png", "csv", "md"):
            assert (tmp_path / f"{name}.{ext}").stat().st_size > 0
    with open(tmp_path / "fig3a.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 9 * 4
    assert {row["curve"] for row in rows} == {"V-P4L-SH 2D", "V-P4L-SH 3D", "V-P4L-DH 2D", "V-P4L-DH 3D"}
    assert "fig3a.md" in capsys.readouterr().out
    # The CSV's points are simulate_point's at the seeds reproduce gives them (the tilt series's
    # point i at seed 100000 + 1000 i), without the baselines.
    level = simulate_point(0.40, 0.0, 2.0, runs=30, seed=100_000, baselines=False)
    first = {row["curve"]: row for row in rows if row["x"] == "0"}
    for curve, point in level.items():
        assert float(first[curve]["mean_position_error_cm"]) == pytest.approx(point.position_cm, abs=5e-5), curve
    # Fig. 10: the nine receivers of both cases, each within a few cm (the paper's mean 2.73 and
    # 2.95 cm), and the table beside the paper's figures.
    with open(tmp_path / "fig10.csv") as handle:
        experiment_rows = list(csv.DictReader(handle))
    assert [row["case"] for row in experiment_rows] == ["same height"] * 9 + ["different heights"] * 9
    errors = np.array([float(row["error_cm"]) for row in experiment_rows])
    assert errors.max() < 10.0 and 1.0 < errors.mean() < 5.0
    table = (tmp_path / "fig10.md").read_text()
    assert "| same height |" in table and "2.73 / 4.56 / 0.60" in table and "over 3 repetitions" in table


def _figure(path) -> dict[str, list[dict]]:
    """A figure's CSV: {curve: its rows in x order}."""
    with open(path) as handle:
        rows = list(csv.DictReader(handle))
    curves: dict[str, list[dict]] = {}
    for row in rows:
        curves.setdefault(row["curve"], []).append(row)
    return curves


def _column(rows, name="mean_position_error_cm") -> np.ndarray:
    return np.array([float(row[name]) for row in rows])


@pytest.mark.slow
def test_reproduce_writes_figures_3b_and_4_to_8_as_they_name(tmp_path, capsys):
    from vlcpose.paper.reproduce import FIGURES

    names = ["fig3a", "fig3b", "fig4", "fig5", "fig6", "fig7", "fig8"]
    assert main(["reproduce", *names, "--runs", "10", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / f"{n}.{e}") for n in names for e in ("png", "csv", "md")]
    figures = {name: _figure(tmp_path / f"{name}.csv") for name in names}
    xs = {
        "fig3b": [0, 5, 10, 15, 20, 25, 30, 35, 40],
        "fig5": [20, 30, 40, 50, 60, 70, 80, 90, 100],
        "fig7": [0, 0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4],
    }
    for name in names:
        assert list(figures[name]) == [label for label, _ in FIGURES[name].curves], name
        for rows in figures[name].values():
            assert _column(rows, "x").tolist() == xs.get(
                name, xs[{"fig3a": "fig3b", "fig4": "fig3b", "fig6": "fig5", "fig8": "fig7"}.get(name, name)]
            )
            assert {row["runs"] for row in rows} == {"10"}
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    # Figs. 4, 6, 8 are the orientation of the series Figs. 3(a), 5, 7 plot the position of: the
    # same runs, so the same numbers; their tables have a panel per axis.
    for position, orientation in (("fig3a", "fig4"), ("fig5", "fig6"), ("fig7", "fig8")):
        for curve, rows in figures[orientation].items():
            assert rows == figures[position][curve], (orientation, curve)
        assert (tmp_path / f"{orientation}.md").read_text().count("mean E_O about") == 3
    # Fig. 3(b), P2 occluded and recovered from its edges: basic V-P4L breaks as the tilt grows
    # (seed 0: 6.7 cm level, 39 cm at 10 degrees), V-P4L-DH 3D stays an order of magnitude below it at 40.
    sh, dh = _column(figures["fig3b"]["V-P4L-SH 3D"]), _column(figures["fig3b"]["V-P4L-DH 3D"])
    assert sh[-1] > 5 * sh[0] and dh[-1] < 0.3 * sh[-1]
    assert not np.array_equal(sh, _column(figures["fig3a"]["V-P4L-SH 3D"]))
    # Fig. 5: a wider luminaire, a smaller error (SH: 15.1 cm at 20 cm wide, 3.1 at 100).
    assert _column(figures["fig5"]["SH: V-P4L"])[-1] < 0.4 * _column(figures["fig5"]["SH: V-P4L"])[0]
    # Fig. 7: exact without noise (basic V-P4L; the DH height search to its grid, 0.37 cm), and
    # the error grows with it; the baselines are drawn beside.
    noise = _column(figures["fig7"]["SH: V-P4L"])
    assert noise[0] == 0.0 and _column(figures["fig7"]["DH: V-P4L"])[0] < 1.0 and noise[-1] > 4 * noise[1]
    assert _column(figures["fig8"]["SH: V-P4L"], "mean_orientation_error_phi_deg")[0] == 0.0
    assert {"SH: P4L", "SH: eCA-RSSR", "DH: P4L", "DH: eCA-RSSR"} <= set(figures["fig7"])


def test_reproduce_seed_and_scene_flags_change_the_runs(tmp_path, capsys):
    def fig3a(*flags) -> np.ndarray:
        out = tmp_path / "_".join(flags or ("default",))
        assert main(["reproduce", "fig3a", "--runs", "30", "--out", str(out), *flags]) == 0
        return np.array([_column(rows) for rows in _figure(out / "fig3a.csv").values()])

    default = fig3a()
    np.testing.assert_array_equal(fig3a(), default)
    assert not np.array_equal(fig3a("--seed", "1"), default)
    # Receivers 1.5-2 m high, nearer the luminaire than the default 0-2 m: smaller errors over
    # the figure, 0.79 of the default's mean (seeds 0-2: 0.79-0.84).
    assert fig3a("--height-range", "1.5", "2.0").mean() < 0.9 * default.mean()
    # The optical axis on the luminaire: other scenes, other errors.
    assert not np.array_equal(fig3a("--aim-offset", "0"), default)
    capsys.readouterr()
