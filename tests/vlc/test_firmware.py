"""The transmitter firmware on its chip: the Arduino sketch built for an ATmega328P, run in simavr,
its LED pin checked chip by chip against `vlc.encode` and decoded as a camera would see it
(firmware/README.md); and `vlcpose firmware-config`, which writes the sketch's configuration.

The simulation tests need Debian's AVR toolchain, the Arduino core and libsimavr: they install
them when missing (firmware/toolchain.sh, as root) and are skipped only where that cannot be done.
"""

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vlcpose import Luminaire, SiteError, VlcposeError
from vlcpose.cli.commands import main
from vlcpose.errors import VlcError
from vlcpose.vlc import FRAME_CHIPS, decode, encode
from vlcpose.vlc.channel import whole_frames
from vlcpose.vlc.firmware import site_luminaire, sketch_config

ROOT = Path(__file__).resolve().parents[2]
SKETCH = ROOT / "firmware" / "arduino" / "vlcpose_tx" / "vlcpose_tx.ino"
PIN_TRACE = ROOT / "build" / "firmware" / "pin_trace"
F_CPU = 16_000_000
# A luminaire away from the origin, tilted, with negative coordinates: every field's sign on air.
TILTED_MM = [[-3200, 12500, 2800], [-3200, 13700, 2800], [-2600, 13700, 3000], [-2600, 12500, 3000]]
TILTED_ID = 513


def sketch_luminaire(text: str):
    """(vertices in mm (4, 3), id) as the sketch's configuration lines set them."""
    vertices = re.search(r"VERTICES_MM\[4\]\[3\] = \{(.*)\};", text).group(1)
    luminaire_id = re.search(r"LUMINAIRE_ID = (\d+);", text).group(1)
    return np.array(re.findall(r"-?\d+", vertices), dtype=int).reshape(4, 3), int(luminaire_id)


def sketch_rate(text: str) -> int:
    return int(re.search(r"CHIP_RATE_HZ = (\d+);", text).group(1))


def configured(text: str, vertices_mm=None, luminaire_id=None, rate=None) -> str:
    """The sketch with the configuration lines a maker would change replaced."""
    if vertices_mm is not None:
        lines = sketch_config(Luminaire(np.array(vertices_mm) / 1000), luminaire_id)
        text = re.sub(
            r"static constexpr int32_t VERTICES_MM.*\nstatic constexpr int32_t LUMINAIRE_ID.*", lambda _: lines, text
        )
    if rate is not None:
        text = re.sub(r"CHIP_RATE_HZ = \d+;", f"CHIP_RATE_HZ = {rate};", text)
    return text


# --- firmware-config and the sketch's configuration: no toolchain needed -------------------------


def write_site(path: Path, luminaires) -> Path:
    path.write_text(json.dumps({"luminaires": luminaires}))
    return path


def test_the_sketch_is_configured_as_firmware_config_prints_it(tmp_path, capsys):
    vertices_mm, luminaire_id = sketch_luminaire(SKETCH.read_text())
    site = write_site(
        tmp_path / "site.json",
        [
            {"id": luminaire_id, "vertices": (vertices_mm / 1000).tolist()},
            {"id": 9, "vertices": (np.array(TILTED_MM) / 1000).tolist()},
        ],
    )
    assert main(["firmware-config", "--site", str(site), "--id", str(luminaire_id)]) == 0
    lines = capsys.readouterr().out.strip()
    assert len(lines.splitlines()) == 2 and lines in SKETCH.read_text()


def test_firmware_config_prints_what_the_frame_carries(tmp_path):
    # Off the millimetre grid: P1 and the edges are rounded, P3 rebuilt, as a receiver rebuilds it.
    vertices = (np.array(TILTED_MM) + 0.4) / 1000
    vertices[2] += 0.0003
    site = write_site(tmp_path / "site.json", [{"id": 65535, "vertices": vertices.tolist()}])
    lines = sketch_config(site_luminaire(site, 65535), 65535)
    vertices_mm, luminaire_id = sketch_luminaire(lines)
    assert luminaire_id == 65535 and vertices_mm.tolist() == TILTED_MM
    assert np.array_equal(encode(Luminaire(vertices_mm / 1000), 65535), encode(site_luminaire(site, 65535), 65535))


def test_firmware_config_reads_a_yaml_site_and_names_what_it_lacks(tmp_path, capsys):
    # The site reader is vlcpose.Site (tests/model/test_site.py has its malformed files).
    site = tmp_path / "site.yaml"
    site.write_text(
        "luminaires:\n  - id: 9\n    vertices: "
        + json.dumps((np.array(TILTED_MM) / 1000).tolist())
        + "\nbeacons:\n  - {frequency: 2000, position: [0, 0, 3]}\n"
    )
    assert main(["firmware-config", "--site", str(site), "--id", "9"]) == 0
    assert sketch_luminaire(capsys.readouterr().out)[0].tolist() == TILTED_MM
    site.write_text("beacons:\n  - {frequency: 2000, position: [0, 0, 3]}\n")
    with pytest.raises(SiteError, match="has no luminaires"):
        site_luminaire(site, 9)
    site.write_text("luminaires:\n  - {id: 1}\n")
    assert main(["firmware-config", "--site", str(site), "--id", "1"]) == 2
    assert r"luminaires[0] lacks vertices" in capsys.readouterr().err


def test_firmware_config_refuses_what_the_frame_cannot_carry(tmp_path, capsys):
    site = write_site(
        tmp_path / "site.json", [{"id": 2, "vertices": [[3000, 0, 3], [3000, 1, 3], [3001, 1, 3], [3001, 0, 3]]}]
    )
    with pytest.raises(VlcError, match="P1"):
        sketch_config(site_luminaire(site, 2), 2)
    assert main(["firmware-config", "--site", str(site), "--id", "3"]) == 2
    assert "luminaire_id 3: site" in capsys.readouterr().err
    assert main(["firmware-config", "--site", str(tmp_path / "none.json"), "--id", "2"]) == 2
    assert "does not exist" in capsys.readouterr().err


CHECKER = r"""
#include <cstdio>
#include "vlc_frame.h"
// One verdict per line of 12 integers (P1..P4 in mm): 1 where VLC_CHECK_CONFIG would pass.
int main()
{
    int32_t v[4][3];
    while (std::scanf("%d %d %d %d %d %d %d %d %d %d %d %d", &v[0][0], &v[0][1], &v[0][2], &v[1][0], &v[1][1],
                      &v[1][2], &v[2][0], &v[2][1], &v[2][2], &v[3][0], &v[3][1], &v[3][2]) == 12) {
        std::printf("%d\n", vlc_check::parallelogram(v) && vlc_check::p1_fits(v) && vlc_check::edges_fit(v) &&
                                vlc_check::receivable(v));
    }
    return 0;
}
"""


def _encodable(vertices_mm) -> bool:
    try:
        # The sender's own tolerance is not the question here: only what the frame and a receiver take.
        encode(Luminaire(vertices_mm / 1000.0, tolerance=1e-9))
    except VlcposeError:  # VlcError, or LuminaireError for an edge of zero length
        return False
    return True


def test_the_compile_time_check_agrees_with_encode(tmp_path):
    """vlc_frame.h's check, run on the host, against `vlc.encode` where the verdict is closest:
    edges and areas around the receiver's tolerance on both sides of a 1 m diagonal, fields at
    their limits."""
    compiler = shutil.which("c++") or shutil.which("g++")
    if compiler is None:
        pytest.skip("no C++ compiler on this machine")
    (tmp_path / "checker.cpp").write_text(CHECKER)
    binary = tmp_path / "checker"
    subprocess.run(
        [
            compiler,
            "-std=c++11",
            "-Wall",
            "-Wextra",
            "-Werror",
            f"-I{ROOT / 'firmware'}",
            str(tmp_path / "checker.cpp"),
            "-o",
            str(binary),
        ],
        check=True,
    )
    rng = np.random.default_rng(3)
    cases = []
    for _ in range(3000):
        length = rng.choice([rng.integers(1, 8), rng.integers(300, 1200), rng.integers(7000, 8192)])
        direction = rng.normal(size=3)
        e2 = np.rint(direction / np.linalg.norm(direction) * length).astype(int)
        # The other edge along the first, off it by about the tolerance: area near tolerance x diagonal.
        tolerance = max(2.0, 0.004 * length)
        e4 = np.rint(rng.choice([-1, 1]) * e2 * rng.uniform(0.05, 1.0) + rng.uniform(-3, 3, 3) * tolerance).astype(int)
        p1 = rng.integers(-10000, 10000, 3)
        if rng.uniform() < 0.2:
            p1[rng.integers(3)] = rng.choice([-2097153, -2097152, 2097151, 2097152])
        if rng.uniform() < 0.2:
            e2[rng.integers(3)] = rng.choice([-8193, -8192, 8191, 8192])
        cases.append(np.stack((p1, p1 + e2, p1 + e2 + e4, p1 + e4)))
    cases.append(np.array([[0, 0, 0], [0, 3, 0], [3, 3, 0], [3, 0, 0]]))  # edges 3 mm against a 2 mm tolerance
    cases.append(np.array([[0, 0, 0], [0, 2, 0], [2, 2, 0], [2, 0, 0]]))  # edges at the tolerance: refused
    skewed = np.array([[0, 0, 0], [0, 400, 0], [401, 400, 0], [400, 0, 0]])
    run = subprocess.run(
        [str(binary)],
        input="\n".join(" ".join(map(str, c.ravel())) for c in [*cases, skewed]),
        capture_output=True,
        text=True,
        check=True,
    )
    verdicts = [line == "1" for line in run.stdout.split()]
    expected = [_encodable(c) for c in cases] + [False]
    assert len(verdicts) == len(expected)
    disagree = [c.tolist() for c, v, e in zip([*cases, skewed], verdicts, expected) if v != e]
    assert not disagree, f"{len(disagree)} disagreements, e.g. {disagree[:3]}"
    assert 0.2 < np.mean(expected) < 0.8, np.mean(expected)  # both verdicts well represented


# --- the sketch built for the Uno and run in simavr ------------------------------------------------


@pytest.fixture(scope="module")
def toolchain():
    """Installs the toolchain if missing; skips where it cannot be installed, with the reason."""
    run = subprocess.run([str(ROOT / "firmware" / "toolchain.sh")], capture_output=True, text=True)
    if run.returncode != 0:
        pytest.skip(run.stderr.strip().splitlines()[-1])
    subprocess.run(
        ["make", "-s", "--no-print-directory", "-C", str(ROOT), str(PIN_TRACE.relative_to(ROOT))], check=True
    )


def build(text: str, folder: Path) -> subprocess.CompletedProcess:
    """`make firmware` for a copy of the sketch: its ELF is folder/build/vlcpose_tx.elf."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "vlcpose_tx.ino").write_text(text)
    return subprocess.run(
        [
            "make",
            "-s",
            "--no-print-directory",
            "-C",
            str(ROOT),
            "firmware",
            f"SKETCH={folder / 'vlcpose_tx.ino'}",
            f"FIRMWARE_BUILD={folder / 'build'}",
        ],
        capture_output=True,
        text=True,
    )


def pin_trace(elf: Path, seconds: float):
    """(cycles of each level change, the level from it on, the cycle the simulation stopped at)."""
    run = subprocess.run([str(PIN_TRACE), str(elf), f"{seconds:.6f}"], capture_output=True, text=True, check=True)
    lines = run.stdout.split("\n")
    end = lines[-2].split()
    assert end[0] == "end", run.stdout[-200:]
    changes = np.array([line.split() for line in lines[:-2]], dtype=np.int64)
    return changes[:, 0], changes[:, 1], int(end[1])


def chips_on_the_pin(cycles, levels, rate):
    """The chips from the first edge to the last, each edge's chip index, and the fitted chip period.

    Every interval between edges must be a whole number of nominal chips (within a quarter
    chip); the period is the least-squares slope of the edge cycles over their chip indices.
    """
    edges, after = cycles[1:], levels[1:]  # cycles[0] is the level at reset
    assert after[0] == 1, "the first edge must raise the pin: a frame starts with the SFD's 1111"
    runs = np.diff(edges) / (F_CPU / rate)
    counts = np.rint(runs).astype(int)
    worst = np.abs(runs - counts).max()
    assert counts.min() >= 1 and worst < 0.25, f"edges off the chip grid by up to {worst:.2f} chip"
    index = np.concatenate(([0], np.cumsum(counts)))
    slope, intercept = np.polyfit(index, edges, 1)
    return np.repeat(after[:-1], counts), index, slope, edges - (intercept + slope * index)


def camera_samples(cycles, levels, end, sample_rate, exposure, phase):
    """The share of each exposure [t, t + exposure) the LED is on, frames every 1 / sample_rate
    seconds from `phase`: exact over the trace's piecewise-constant level."""
    times_edges = cycles / F_CPU
    on_before = np.concatenate(([0.0], np.cumsum(levels[:-1] * np.diff(times_edges))))

    def on_time(t):
        k = np.searchsorted(times_edges, t, side="right") - 1
        return on_before[k] + levels[k] * (t - times_edges[k])

    times = np.arange(phase, end / F_CPU - exposure, 1.0 / sample_rate)
    return (on_time(times + exposure) - on_time(times)) / exposure, times


def run_sketch(text, folder, frames=4):
    """Builds and simulates a sketch for its setup plus `frames` frames; returns what
    the test asserts on, the configuration and the build's size line."""
    built = build(text, folder)
    assert built.returncode == 0, built.stdout + built.stderr
    rate = sketch_rate(text)
    cycles, levels, end = pin_trace(folder / "build" / "vlcpose_tx.elf", 0.01 + frames * FRAME_CHIPS / rate)
    return cycles, levels, end, built.stdout.strip()


# The paper's 750 chips/s (1500 fps, 2 samples a chip), and rolling-shutter rates of some kHz up to
# the 30 kHz of tests/vlc/test_vlc.py's rolling-shutter case: rates 16 MHz does not divide, so that the
# timer's rounding shows.
RATES = [750, 2400, 7500, 30000]


@pytest.mark.parametrize("rate", RATES)
def test_the_led_pin_carries_the_configured_frame(toolchain, tmp_path, rate):
    text = SKETCH.read_text()
    if rate != sketch_rate(text):
        # Another rate, and another luminaire too: the lines firmware-config prints, pasted.
        text = configured(text, TILTED_MM, TILTED_ID, rate)
    cycles, levels, end, size = run_sketch(text, tmp_path)
    vertices_mm, luminaire_id = sketch_luminaire(text)
    luminaire = Luminaire(vertices_mm / 1000.0)
    frame = encode(luminaire, luminaire_id)

    chips, index, period, residual = chips_on_the_pin(cycles, levels, rate)
    error = F_CPU / period / rate - 1.0
    jitter = np.abs(residual).max() / period
    flash, ram = re.search(r"flash (\d+) .* RAM (\d+) ", size).groups()
    print(
        f"\n{rate} chips/s: period {period:.3f} cycles, rate error {error * 1e6:+.1f} ppm, edge jitter"
        f" {np.abs(residual).max():.1f} cycles peak ({jitter:.1e} chip), {residual.std():.2f} rms;"
        f" flash {flash} B, RAM {ram} B"
    )
    assert abs(error) < 1e-3
    # One instruction of simavr's timer granularity; an edge set by software in the ISR would
    # move by the interrupt latency and Timer0's ISR, tens of cycles.
    assert np.abs(residual).max() <= 4
    expected = np.tile(frame, chips.size // FRAME_CHIPS + 1)[: chips.size]
    wrong = np.flatnonzero(chips != expected)
    assert wrong.size == 0, (
        f"{wrong.size} chips differ from vlc.encode's, the first chip {wrong[0] % FRAME_CHIPS}"
        f" of frame {wrong[0] // FRAME_CHIPS}"
    )
    assert chips.size >= 3 * FRAME_CHIPS
    # The pin goes on changing to the end: no stop after the last whole frame seen.
    assert end - cycles[-1] < 5 * period

    sample_rate = 2.0 * rate  # 1500 fps at 750 chips/s; a rolling shutter's rows at the others
    samples, times = camera_samples(cycles, levels, end, sample_rate, 0.5 / sample_rate, 0.37 / sample_rate)
    rng = np.random.default_rng(rate)
    packets = decode(2.0 + samples + rng.normal(0.0, 0.05, samples.size), times, float(rate))
    assert len(packets) >= whole_frames(cycles[1] / F_CPU, F_CPU / period, times) >= 3
    for packet in packets:
        assert packet.luminaire_id == luminaire_id
        np.testing.assert_allclose(packet.luminaire.vertices_world, luminaire.vertices_world, atol=1e-12)


@pytest.mark.parametrize(
    "change, message",
    [
        (([[0, 0, 1750], [0, 400, 1750], [400, 400, 1750], [400, 1, 1750]], 1), "must be 0 \\(a parallelogram"),
        (([[2097152, 0, 0], [2097152, 400, 0], [2097552, 400, 0], [2097552, 0, 0]], 1), "P1 must be in"),
        (([[0, 0, 0], [0, 8192, 0], [400, 8192, 0], [400, 0, 0]], 1), "P2 - P1 and P4 - P1 must be in"),
        (([[0, 0, 0], [0, 8000, 0], [1, 8015, 0], [1, 15, 0]], 1), "a receiver would refuse"),
        ((None, 65536), "LUMINAIRE_ID must be in \\[0, 65535\\]"),
        ("CHIP_RATE_HZ = 244;", "CHIP_RATE_HZ too low"),
        ("CHIP_RATE_HZ = 32100;", "CHIP_RATE_HZ too high"),
    ],
)
def test_a_configuration_the_frame_cannot_carry_does_not_build(toolchain, tmp_path, change, message):
    text = SKETCH.read_text()
    if isinstance(change, str):
        text = re.sub(r"CHIP_RATE_HZ = \d+;", change, text)
    elif change[0] is None:
        text = re.sub(r"LUMINAIRE_ID = \d+;", f"LUMINAIRE_ID = {change[1]};", text)
    else:
        # Written by hand, not by firmware-config (which refuses these).
        rows = ", ".join("{" + ", ".join(map(str, row)) + "}" for row in change[0])
        text = re.sub(r"VERTICES_MM\[4\]\[3\] = \{.*\};", f"VERTICES_MM[4][3] = {{{rows}}};", text)
    built = build(text, tmp_path)
    assert built.returncode != 0
    assert re.search("static assertion failed: .*" + message, built.stderr), built.stderr
