"""Lossless codecs for `vlcpose render`'s videos (issue 39, item 3): for each codec and setting,
the CPU a frame to encode and to decode (every thread's), the wall time a frame on this machine's
cores, the size a frame, and whether every frame read back is the frame written, to the bit.

The frames are `vlcpose render --full-frames`'s (`paper.demo.default_rendering`, 1920 x 1200,
8-bit, noisy), made once and held; "render" is the CPU a frame of making them. Each codec writes
them to a temporary .mkv through PyAV with its options, then reads them back.

    python benchmarks/bench_codecs.py --frames 60
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from vlcpose.paper.demo import default_rendering

# (label, codec, pixel format, options, encoder thread type): FFV1 with the settings its
# encoder takes (coder 0 Golomb-Rice, 1 range coder; context 0 small, 1 large; slices), and the
# other lossless codecs this FFmpeg writes in grey.
CANDIDATES = [
    ("ffv1 level3 golomb slices4", "ffv1", "gray", {"level": "3", "slices": "4"}, "SLICE"),
    ("ffv1 level3 range slices4", "ffv1", "gray", {"level": "3", "slices": "4", "coder": "1"}, "SLICE"),
    (
        "ffv1 level3 golomb ctx0 s16",
        "ffv1",
        "gray",
        {"level": "3", "slices": "16", "coder": "0", "context": "0"},
        "SLICE",
    ),
    ("ffv1 level1 golomb (frames)", "ffv1", "gray", {"level": "1", "coder": "0", "g": "1"}, "FRAME"),
    ("ffvhuff (frames)", "ffvhuff", "gray", {}, "FRAME"),
    ("ffvhuff pred median", "ffvhuff", "gray", {"pred": "median"}, "FRAME"),
    ("magicyuv pred left (default)", "magicyuv", "gray", {}, "SLICE"),
    ("magicyuv pred left", "magicyuv", "gray", {"pred": "left"}, "SLICE"),
    ("magicyuv pred gradient", "magicyuv", "gray", {"pred": "gradient"}, "SLICE"),
    ("magicyuv pred median", "magicyuv", "gray", {"pred": "median"}, "SLICE"),
    ("jpegls", "jpegls", "gray", {}, "FRAME"),
]


def cpu_seconds() -> float:
    """This process's CPU seconds so far, every thread's (FFmpeg's included)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def rendered(count: int, seed: int) -> tuple[list[np.ndarray], float]:
    """The first `count` full frames of `vlcpose render --full-frames`, and the CPU ms a frame."""
    rendering = default_rendering(seed=seed, roi=False)
    cpu = cpu_seconds()
    frames = [image for _, image in zip(range(count), rendering.frames)]
    return frames, 1000 * (cpu_seconds() - cpu) / count


def encode(path: Path, frames, codec: str, pix_fmt: str, options: dict, thread_type: str) -> tuple[float, float]:
    """(CPU ms, wall ms) a frame to write `frames` to `path`."""
    import av

    cpu, wall = cpu_seconds(), time.perf_counter()
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=Fraction(165), options=options)
        stream.height, stream.width = frames[0].shape
        stream.pix_fmt = pix_fmt
        stream.thread_type = thread_type
        stream.thread_count = 0
        for k, image in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(image, format=pix_fmt)
            frame.pts = k
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    n = len(frames)
    return 1000 * (cpu_seconds() - cpu) / n, 1000 * (time.perf_counter() - wall) / n


def decode(path: Path, frames) -> tuple[float, float, bool]:
    """(CPU ms, wall ms) a frame to read `path` back, and whether every frame is the one written."""
    import av

    cpu, wall, same, count = cpu_seconds(), time.perf_counter(), True, 0
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        stream.thread_count = 0
        for image in container.decode(stream):
            got = image.to_ndarray(format="gray")
            same &= count < len(frames) and np.array_equal(got, frames[count])
            count += 1
    n = len(frames)
    return 1000 * (cpu_seconds() - cpu) / n, 1000 * (time.perf_counter() - wall) / n, same and count == n


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60, help="full frames (default 60)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--only", nargs="*", help="codecs (labels starting so) to measure")
    args = parser.parse_args(argv)
    frames, render_ms = rendered(args.frames, args.seed)
    print(f"{args.frames} frames of 1920 x 1200: render {render_ms:.1f} ms of CPU a frame (indicative: shared machine)")
    print(f"{'codec':30s} {'encode CPU':>10s} {'wall':>6s} {'decode CPU':>10s} {'wall':>6s} {'MB/frame':>8s}  lossless")
    with tempfile.TemporaryDirectory() as folder:
        for label, codec, pix_fmt, options, thread_type in CANDIDATES:
            if args.only and not any(label.startswith(o) for o in args.only):
                continue
            # Matroska takes FFV1 alone of these (as PyAV asks it); AVI takes every one.
            path = Path(folder) / ("codec.mkv" if codec == "ffv1" else "codec.avi")
            enc_cpu, enc_wall = encode(path, frames, codec, pix_fmt, options, thread_type)
            dec_cpu, dec_wall, same = decode(path, frames)
            size = path.stat().st_size / 1e6 / args.frames
            print(
                f"{label:30s} {enc_cpu:10.1f} {enc_wall:6.1f} {dec_cpu:10.1f} {dec_wall:6.1f} {size:8.3f}  {same}",
                flush=True,
            )
            path.unlink()


if __name__ == "__main__":
    main()
