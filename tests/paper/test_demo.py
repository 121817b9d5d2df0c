"""The bundled demo: its capture's length, its figure's parts, and the figure itself (demo.py)."""

import re
from types import SimpleNamespace

import numpy as np
import pytest

from vlcpose.errors import ArgumentError
from vlcpose.paper.demo import chip_waveform, default_capture, ellipsoid, shortest_seconds
from vlcpose.sim.paper import experiment_luminaire
from vlcpose.vlc.frame import SFD


def test_the_shortest_capture_spans_two_vlc_frames():
    # 2 frames x 412 chips x 2.5 camera frames per chip, and the one frame that closes the span.
    assert shortest_seconds(True) == 1.38 and shortest_seconds(False) == 12.5
    with pytest.raises(ArgumentError) as error:
        default_capture(seconds=1.3)
    assert str(error.value).endswith("seconds= must be at least 1.38")


def test_ellipsoid_is_the_three_sigma_surface():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 3))
    covariance = a @ a.T + 0.1 * np.eye(3)
    points = ellipsoid(covariance).reshape(3, -1)
    distance = np.einsum("in,ij,jn->n", points, np.linalg.inv(covariance), points)
    np.testing.assert_allclose(distance, 9.0, rtol=1e-9)


@pytest.mark.slow
def test_demo_prints_the_error_and_draws_its_figure(tmp_path, capsys):
    import matplotlib.image

    from vlcpose.cli.commands import main

    assert main(["demo", "--out", str(tmp_path / "demo.png")]) == 0
    out = capsys.readouterr().out
    error_cm = float(re.search(r"error ([0-9.]+) cm", out).group(1))
    assert error_cm < 0.5
    assert matplotlib.image.imread(tmp_path / "demo.png").shape[:2] == (855, 1260)
    # Another seed: the receiver at the same grid point, turned otherwise, and located as well.
    assert main(["demo", "--seed", "2", "--out", str(tmp_path / "two.png")]) == 0
    other = capsys.readouterr().out
    assert (tmp_path / "two.png").is_file()

    def truth(printed):
        line = next(line for line in printed.splitlines() if line.startswith("true pose"))
        return line.split("cm")[0], line.split("euler")[1]

    assert truth(out)[0] == truth(other)[0] and truth(out)[1] != truth(other)[1]
    assert float(re.search(r"error ([0-9.]+) cm", other).group(1)) < 0.5


def test_chip_waveform_starts_with_the_delimiter_at_the_decoded_time():
    located = SimpleNamespace(
        luminaire=experiment_luminaire(False), luminaire_id=1, packets=[SimpleNamespace(time=0.25)]
    )
    times, chips = chip_waveform(located, 600.0, count=8)
    np.testing.assert_array_equal(chips[::2], SFD)
    np.testing.assert_allclose(times[::2], 0.25 + np.arange(8) / 600.0)
    np.testing.assert_allclose(times[1::2] - times[::2], 1 / 600.0)
