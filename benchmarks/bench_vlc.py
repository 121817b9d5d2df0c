"""The VLC link's figures: packet success against SNR and samples per chip, false accepts over
random windows, and decoding speed against real time.

Run: .venv/bin/python benchmarks/bench_vlc.py [--streams 30] [--windows 10000000]
Conditions per stream (seeded): random transmitter phase, clock error uniform in +-2 %, exposure
uniform over 20-100 % of the frame period, 1 % dropped frames, ambient light drifting by 30 %,
white noise at the given SNR, 1500 samples/s, 4 s per stream.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import vlcpose
from vlcpose.vlc import decode, encode
from vlcpose.vlc.channel import stream, whole_frames
from vlcpose.vlc.frame import FRAME_BITS, crc_ok, parse

SAMPLE_RATE = 1500.0
LUMINAIRE = vlcpose.Luminaire(np.array([[0, 0, 1750], [0, 400, 1750], [400, 400, 1750], [400, 0, 1750]]) / 1000)


def success_rate(snr_db: float, samples_per_chip: float, streams: int, seed: int):
    chips = encode(LUMINAIRE, 1)
    got = expected = wrong = 0
    for k in range(streams):
        rng = np.random.default_rng(seed + k)
        clock_error = rng.uniform(-0.02, 0.02)
        chip_rate = SAMPLE_RATE / samples_per_chip
        x, t, start = stream(
            chips,
            chip_rate,
            SAMPLE_RATE,
            4.0,
            seed + k,
            snr_db=snr_db,
            clock_error=clock_error,
            exposure=rng.uniform(0.2, 1.0) / SAMPLE_RATE,
            drop_rate=0.01,
            drift=0.3,
        )
        packets = decode(x, t, chip_rate)
        wrong += sum(
            p.luminaire_id != 1 or not np.allclose(p.luminaire.vertices_world, LUMINAIRE.vertices_world)
            for p in packets
        )
        got += len(packets)
        expected += whole_frames(start, chip_rate * (1 + clock_error), t)
    return min(got, expected) / max(expected, 1), wrong


def false_accepts(windows: int, seed: int) -> tuple[int, int]:
    """Random 202-bit windows whose CRC, version and geometry all pass: (CRC passes, packets)."""
    rng = np.random.default_rng(seed)
    passed = packets = 0
    chunk = 200_000
    for start in range(0, windows, chunk):
        bits = rng.integers(0, 2, (min(chunk, windows - start), FRAME_BITS), dtype=np.uint8)
        good = np.flatnonzero(crc_ok(bits))
        passed += good.size
        packets += sum(parse(bits[i]) is not None for i in good)
    return passed, packets


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--streams", type=int, default=30)
    parser.add_argument("--windows", type=int, default=10_000_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    spcs = (2.0, 2.37, 3.0, 4.0)
    print(f"packet success rate, {args.streams} streams of 4 s per cell (impairments: see the docstring)")
    print("SNR dB  " + "  ".join(f"{s:>5.2f} sp/c" for s in spcs) + "   wrong packets")
    for snr in (0, 2, 4, 6, 8, 10, 12, 15, 20):
        cells, wrong = [], 0
        for spc in spcs:
            rate, bad = success_rate(snr, spc, args.streams, args.seed + 1000 * snr)
            cells.append(rate)
            wrong += bad
        print(f"{snr:6d}  " + "  ".join(f"{100 * c:9.1f}%" for c in cells) + f"   {wrong}")
    start = time.perf_counter()
    passed, packets = false_accepts(args.windows, args.seed + 7)
    print(
        f"false accepts over {args.windows:,} random {FRAME_BITS}-bit windows: CRC+version passed {passed},"
        f" packets produced {packets}  ({time.perf_counter() - start:.1f} s)"
    )
    x, t, _ = stream(
        encode(LUMINAIRE, 1),
        750.0,
        SAMPLE_RATE,
        60.0,
        args.seed + 9,
        snr_db=10.0,
        clock_error=0.01,
        drop_rate=0.01,
        drift=0.3,
    )
    decode(x[:5000], t[:5000], 750.0)
    start = time.perf_counter()
    found = decode(x, t, 750.0)
    seconds = time.perf_counter() - start
    print(
        f"decoding 60 s of a 1500 samples/s stream took {seconds:.3f} s: {60.0 / seconds:.0f} x real time"
        f" ({len(found)} packets)"
    )


if __name__ == "__main__":
    main()
