"""Soak (issue 39, item 5): a simulated live stream for `--minutes`: capture files played live
through the live path (`io.sources.Source`, live: the oldest frame dropped when the locator lags,
as a camera's driver drops them) and located frame by frame at its arrival
(`locating.stream.Stream`, geometry "previous").

Full frames (default): `--files` captures of four panels in view (bench_stream.py's), each of a
camera pose, noise and transmitters of its own seed. 165 fps of full frames is beyond this
2-core machine, so they are played at `--fps` (default 30: the frames keep their capture times,
which the VLC decode needs; only the pace is slower). --roi: the bundled 1920 x 60 region of
interest at its own 1,500 fps. Either way each capture is a stream of its own (a pose of its
own: a new Locator, decoding afresh), played one after another in the same process, in turn,
for the whole time.

Printed each minute: the process's resident memory now and its peak so far, frames delivered by
the source, dropped by its queue, and handed back by the stream (one result a frame: "lost" is
delivered minus handed back, which must be 0), with a pose and ok. At the end: the peak at the end
against the peak at the first minute, results by status, and the fraction of ok poses within the
95 % ellipsoid of their reported covariance against the capture's truth, and their mean NEES: position alone
(chi-square, 3 degrees of freedom) and the whole pose (rotation perturbation and position, 6;
docs/conventions.md, "Uncertainty"), counted once per detection of a capture (the frames of a
window share its corners' pose; a region of interest's, once per capture: its key frame's); a
capture played again gives the same detections. One capture's detections share its pose and
its corners' errors: the coverage is over `--files` independent poses.

    python benchmarks/soak_stream.py --minutes 10
    python benchmarks/soak_stream.py --minutes 10 --roi
"""

from __future__ import annotations

import argparse
import bisect
import resource
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).parent))

from bench_stream import four_panels  # noqa: E402

from vlcpose.io import write_rendering  # noqa: E402
from vlcpose.io.sources import Source, SourceInfo  # noqa: E402
from vlcpose.locating.stream import Stream  # noqa: E402
from vlcpose.model.capture import iter_npz_frames, read_npz_header  # noqa: E402
from vlcpose.paper.demo import default_rendering  # noqa: E402

# The 95 % quantiles of the chi-square distribution with 3 and 6 degrees of freedom.
CHI2_95 = {3: 7.814727903251178, 6: 12.591587243743977}


def resident_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@dataclass
class Tally:
    """What the soak counts over all its streams."""

    delivered: int = 0
    dropped: int = 0
    handed: int = 0
    posed: int = 0
    ok: int = 0
    statuses: dict = field(default_factory=dict)
    counted: int = 0
    inside: dict = field(default_factory=lambda: dict.fromkeys(CHI2_95, 0))
    nees: dict = field(default_factory=lambda: dict.fromkeys(CHI2_95, 0.0))
    seen: set = field(default_factory=set)

    def add(self, frame, truth, key) -> None:
        """One result of the stream; truth: the frame's true pose; key: its detection's, across streams."""
        self.handed += 1
        self.statuses[str(frame.status)] = self.statuses.get(str(frame.status), 0) + 1
        if frame.result is None:
            return
        self.posed += 1
        self.ok += bool(frame.ok)
        if not frame.ok or frame.result.covariance is None or key in self.seen:
            return
        self.seen.add(key)
        pose = frame.result.pose
        omega = Rotation.from_matrix(pose.rotation @ truth.rotation.T).as_rotvec()
        error = np.concatenate((omega, pose.position - truth.position))
        covariance = frame.result.covariance
        scores = {3: float(error[3:] @ np.linalg.solve(covariance[3:, 3:], error[3:]))}
        scores[6] = float(error @ np.linalg.solve(covariance, error))
        for dof, score in scores.items():
            self.inside[dof] += score <= CHI2_95[dof]
            self.nees[dof] += score
        self.counted += 1


def paced(paths, heads, end: float, fps: float, passes: list):
    """A reader of (time, image): the files in turn, again and again, until the wall clock's
    `end` (time.monotonic), one frame every 1/fps s (the times are the captures', continued pass
    after pass); each pass recorded in `passes` as (first frame's index, file, pass)."""

    def reader():
        offset, index, started = 0.0, 0, time.monotonic()
        for turn in range(sys.maxsize):
            for k, (path, head) in enumerate(zip(paths, heads)):
                passes.append((index, k, turn))
                interval = float(np.median(np.diff(head.times)))
                for t, image in zip(head.times, iter_npz_frames(path)):
                    due = started + index / fps
                    if due >= end:
                        return
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    yield offset + t, image
                    index += 1
                offset += float(head.times[-1]) + interval

    return reader


def source_of(name: str, head, fps: float, reader) -> Source:
    """A live source (frames dropped when the locator lags) of the reader's frames."""
    info = SourceInfo(name, "frames", True, fps, None, head.camera, head.chip_rate, head.key_frame, head.roi_origin)
    return Source(info, reader)


def report(minute: int, tally: Tally, source: Source | None) -> float:
    delivered = tally.delivered + (source.delivered if source else 0)
    dropped = tally.dropped + (source.dropped if source else 0)
    most = peak_mb()
    print(
        f"minute {minute:3d}: RSS {resident_mb():6.0f} MB, peak {most:6.0f} MB; delivered {delivered},"
        f" dropped {dropped}, handed back {tally.handed} (lost {delivered - tally.handed}), with a pose"
        f" {tally.posed}, ok {tally.ok}",
        flush=True,
    )
    return most


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--roi", action="store_true", help="the 1500 fps region of interest instead of full frames")
    parser.add_argument("--files", type=int, help="captures of different seeds (default 6; with --roi 12)")
    parser.add_argument("--seconds", type=float, help="each capture's length, s (default 7; with --roi 2)")
    parser.add_argument("--fps", type=float, help="frames played a second (default 30; with --roi the capture's)")
    parser.add_argument(
        "--sigma-px",
        type=float,
        help="the corners' pixel sigma the covariances are made at (default the Locator's; --roi 0.05)",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    # 2 s of ROI: its decode (a whole VLC frame, wherever the cycle starts, by 1.38 s) with room
    # for the frames the queue drops.
    args.seconds = args.seconds or (2.0 if args.roi else 7.0)
    args.files = args.files or (12 if args.roi else 6)
    with tempfile.TemporaryDirectory() as folder:
        paths, started = [], time.monotonic()
        for k in range(args.files):
            path = Path(folder) / f"capture_{k}.npz"
            if args.roi:
                write_rendering(default_rendering(seed=args.seed + k, seconds=args.seconds, roi=True), path)
            else:
                four_panels(path, args.seconds, args.seed + k)
            paths.append(path)
        heads = [read_npz_header(p) for p in paths]
        native = 1.0 / float(np.median(np.diff(heads[0].times)))
        fps = args.fps or (native if args.roi else 30.0)
        print(
            f"soak: {args.files} capture(s) of {args.seconds:g} s (rendered in {time.monotonic() - started:.0f} s),"
            f" each its own stream, in turn for {args.minutes:g} min, played at {fps:g} fps"
            f" (captured at {native:g} fps)",
            flush=True,
        )
        sigma = args.sigma_px or (0.05 if args.roi else None)
        options = {} if sigma is None else {"sigma_px": sigma}
        print(f"sigma_px {'the Locator default' if sigma is None else sigma}", flush=True)
        tally, minute, first_peak, started = Tally(), 1, None, time.monotonic()
        end = started + 60.0 * args.minutes
        turn = 0
        while time.monotonic() < end:
            group = [turn % len(paths)]
            passes: list = []
            reader = paced([paths[k] for k in group], [heads[k] for k in group], end, fps, passes)
            head = heads[group[0]]
            reader = once(reader, head.times.size)
            source = source_of(f"soak {turn}", head, fps, reader)
            stream = Stream(source, head.camera, chip_rate=head.chip_rate, geometry="previous", **options)
            for streamed in stream:
                frame = streamed.frame
                first, k, _ = passes[bisect.bisect_right(passes, (frame.index, sys.maxsize, 0)) - 1]
                truth = heads[group[k]].truth[int(frame.index - first)]
                # A region of interest's poses all come from its capture's key frame: one pose a capture.
                tally.add(frame, truth, (group[k],) if args.roi else (group[k], frame.detection))
                if time.monotonic() - started >= 60.0 * minute:
                    most = report(minute, tally, source)
                    first_peak = first_peak or most
                    minute += 1
                if time.monotonic() >= end:
                    source.close()
                    break
            tally.delivered += source.delivered
            tally.dropped += source.dropped
            turn += 1
        most = peak_mb()
        change = "no minute mark yet" if first_peak is None else f"{100 * (most / first_peak - 1):+.1f} % on minute 1's"
        inside = ", ".join(
            f"{dof} dof {tally.inside[dof]}/{tally.counted} = {tally.inside[dof] / max(tally.counted, 1):.3f}"
            for dof in CHI2_95
        )
        print(
            f"end ({(time.monotonic() - started) / 60:.1f} min, {turn} stream(s)): peak {most:.0f} MB"
            f" ({change}); delivered {tally.delivered},"
            f" dropped {tally.dropped}, handed back {tally.handed} (lost {tally.delivered - tally.handed}),"
            f" with a pose {tally.posed}, ok {tally.ok}"
        )
        print(
            f"within the 95 % ellipsoid, of the distinct detections' ok poses: {inside} (expected 0.95 at a known"
            " sigma_px; at the residuals' noise of four panels, a t of 26 degrees of freedom: 0.94 and 0.93)"
        )
        means = ", ".join(f"{dof} dof {tally.nees[dof] / max(tally.counted, 1):.2f}" for dof in CHI2_95)
        print(f"NEES mean: {means} (expected 3 and 6)")
        print("results by status: " + ", ".join(f"{name} {n}" for name, n in sorted(tally.statuses.items())))


def once(reader, count: int):
    """The reader's first `count` frames: one pass of one capture."""

    def first():
        for _, item in zip(range(count), reader()):
            yield item

    return first


if __name__ == "__main__":
    main()
