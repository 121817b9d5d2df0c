"""Soak (issue 39, item 5): a simulated live stream for `--minutes`, a capture file played in real
time through the live path (`io.sources.Source`, live: the oldest frame dropped when the locator
lags, as a camera's driver drops them) and located frame by frame at its arrival
(`locating.stream.Stream`, geometry "previous").

The stream loops over `--files` captures of different seeds (full frames: four panels in view at
165 fps, as bench_stream.py renders them; --roi: the bundled 1500 fps region of interest), each
pass's times continuing the last's. Printed each minute: the process's resident memory now and
its peak so far, frames delivered by the source, dropped by its queue, and located (a pose solved).
At the end: the peak at the end against the peak at the first minute, and the fraction of ok poses
whose position lies within the 95 % ellipsoid of its reported covariance (chi-square, 3 degrees of
freedom), counted once per detection (the frames of one window repeat its corners' pose).

    python benchmarks/soak_stream.py --minutes 10
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from bench_stream import four_panels  # noqa: E402

from vlcpose.io import write_rendering  # noqa: E402
from vlcpose.io.sources import Source, SourceInfo  # noqa: E402
from vlcpose.locating.stream import Stream  # noqa: E402
from vlcpose.model.capture import iter_npz_frames, read_npz_header  # noqa: E402
from vlcpose.paper.demo import default_rendering  # noqa: E402

# The 95 % quantile of the chi-square distribution with 3 degrees of freedom.
CHI2_3_95 = 7.814727903251178


def resident_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def looping(paths, minutes: float):
    """(time, image) of the files in turn, again and again, for `minutes` of capture time."""
    heads = [read_npz_header(p) for p in paths]
    offset, end = 0.0, 60.0 * minutes

    def reader():
        nonlocal offset
        while True:
            for path, head in zip(paths, heads):
                interval = float(np.median(np.diff(head.times)))
                for t, image in zip(head.times, iter_npz_frames(path)):
                    if offset + t >= end:
                        return
                    yield offset + t, image
                offset += float(head.times[-1]) + interval

    return heads, reader


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--roi", action="store_true", help="the 1500 fps region of interest instead of full frames")
    parser.add_argument("--files", type=int, default=2, help="captures of different seeds looped over (default 2)")
    parser.add_argument("--seconds", type=float, help="each capture's length, s (default 7; with --roi 1.4)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    args.seconds = args.seconds or (1.4 if args.roi else 7.0)
    with tempfile.TemporaryDirectory() as folder:
        paths = []
        for k in range(args.files):
            path = Path(folder) / f"capture_{k}.npz"
            if args.roi:
                write_rendering(default_rendering(seed=args.seed + k, seconds=args.seconds, roi=True), path)
            else:
                four_panels(path, args.seconds, args.seed + k, pose_seed=args.seed)
            paths.append(path)
        heads, reader = looping(paths, args.minutes)
        fps = 1.0 / float(np.median(np.diff(heads[0].times)))
        head = heads[0]
        info = SourceInfo(
            "soak", "frames", True, fps, None, head.camera, head.chip_rate, head.key_frame, head.roi_origin
        )
        source = Source(info, reader, realtime=True)
        stream = Stream(
            source,
            head.camera,
            chip_rate=head.chip_rate,
            geometry="previous",
            **({"sigma_px": 0.05} if args.roi else {}),
        )
        print(f"soak: {args.files} capture(s) of {args.seconds:g} s looped for {args.minutes:g} min at {fps:g} fps")
        started, minute, located, first_peak = time.monotonic(), 1, 0, None
        inside, counted, seen = 0, 0, set()
        # One pose for every file (their noise and transmitters differ).
        truth = heads[0].truth.position[0]
        statuses: dict[str, int] = {}
        for streamed in stream:
            frame = streamed.frame
            statuses[str(frame.status)] = statuses.get(str(frame.status), 0) + 1
            if frame.result is not None:
                located += 1
                key = (frame.detection, frame.used)
                if frame.ok and frame.result.covariance is not None and key not in seen:
                    seen.add(key)
                    error = frame.result.pose.position - truth
                    sigma = frame.result.covariance[3:, 3:]
                    inside += float(error @ np.linalg.solve(sigma, error)) <= CHI2_3_95
                    counted += 1
            if time.monotonic() - started >= 60.0 * minute:
                now, most = resident_mb(), peak_mb()
                first_peak = first_peak or most
                print(
                    f"minute {minute:3d}: RSS {now:6.0f} MB, peak {most:6.0f} MB; delivered {source.delivered},"
                    f" dropped {source.dropped}, located {located}",
                    flush=True,
                )
                minute += 1
        most = peak_mb()
        print(
            f"end ({(time.monotonic() - started) / 60:.1f} min): peak {most:.0f} MB"
            f" ({100 * (most / (first_peak or most) - 1):+.1f} % on the first minute's); delivered {source.delivered},"
            f" dropped {source.dropped}, located {located}; within the 95 % ellipsoid:"
            f" {inside}/{counted} = {inside / max(counted, 1):.3f} of the distinct detections' ok poses"
        )
        print("frames by status: " + ", ".join(f"{name} {n}" for name, n in sorted(statuses.items())))


if __name__ == "__main__":
    main()
