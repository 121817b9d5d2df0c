"""`vlcpose reproduce` (reproduce.py) and the Section VI scenarios (sim/paper.py)."""

import csv

import numpy as np

import vlcpose
from vlcpose.cli import main
from vlcpose.reproduce import experiment, simulate_point
from vlcpose.sim import random_scenes
from vlcpose.lines import fit_line
from vlcpose.sim.paper import experiment_scenes, occluded_observation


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
