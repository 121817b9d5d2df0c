"""`vlcpose locate` through the stream (`vlcpose.stream`): a capture file read frame by frame, or
with --live a camera, a URL or a file played at its own rate (--realtime); each pose written and
flushed as it is solved (`sink.PoseSink`), so that a run stopped anywhere leaves a valid pose file
of every frame solved before, and a message says where it stopped."""

from __future__ import annotations

import signal
import sys
from collections import deque

import numpy as np

from ..errors import CaptureError, SourceError
from ..io.sources import QUEUE
from .arguments import COUNT, NON_NEGATIVE, POSITIVE
from .format import format_pose
from .progress import Progress
from .sink import PoseSink

# The camera controls --live passes to a device (io.live.CONTROLS; the frame rate is --fps).
CONTROL_FLAGS = ("exposure", "gain", "width", "height")
# The latest poses' latencies kept for the median the run reports (bounded: a stream may last hours).
LATENCIES = 10_000


def poses_output(text: str) -> str:
    """An argparse type: where `locate` writes its poses, refused before the work: poses.csv,
    poses.json, poses.jsonl (JSON lines) or - (JSON lines on stdout)."""
    import argparse
    from pathlib import Path

    if text != "-" and Path(text).suffix.lower() not in (".csv", ".json", ".jsonl"):
        raise argparse.ArgumentTypeError(
            f"expected poses.csv or poses.json (or poses.jsonl, or - for JSON lines on stdout), got {text!r}"
        )
    return text


def add_arguments(p) -> None:
    """The stream's arguments of `vlcpose locate`."""
    group = p.add_argument_group("streams (vlcpose.stream; docs/streams.md)")
    group.add_argument(
        "--live",
        action="store_true",
        help="INPUT is a live source: a V4L2 device (/dev/video0 or its index), a network stream (rtsp://,"
        " http://, ...) or, with --realtime, a capture file played at its own frame rate; each frame's pose is"
        " made as it arrives (--geometry previous) and written at once, with its capture time and its latency",
    )
    group.add_argument(
        "--realtime", action="store_true", help="play a capture file at its own frame rate, as a camera delivers it"
    )
    group.add_argument(
        "--timeout",
        type=POSITIVE,
        default=10.0,
        help="seconds without a frame before the source is taken as stalled (default 10)",
    )
    group.add_argument(
        "--queue",
        type=COUNT,
        default=QUEUE,
        help=f"frames that may wait between the source and the locator (default {QUEUE}); past it a live source"
        " drops its oldest frame (counted), as a camera's driver does",
    )
    group.add_argument(
        "--geometry",
        choices=("own-window", "previous"),
        help="a frame's corners from its own window (the default for a file: a window's poses when it"
        " completes) or from the latest completed one (the default for --live: each pose at once)",
    )
    group.add_argument("--exposure", type=POSITIVE, help="with --live on a device: exposure, in the driver's units")
    group.add_argument("--gain", type=NON_NEGATIVE, help="with --live on a device: gain, in the driver's units")
    group.add_argument("--width", type=POSITIVE, help="with --live on a device: frame width, px (a region of interest)")
    group.add_argument("--height", type=POSITIVE, help="with --live on a device: frame height, px")


class _Terminated(Exception):
    """SIGTERM, turned into an exception so that the pose file is closed as for Ctrl-C."""


def _terminate(signum, frame):
    raise _Terminated()


def run(args) -> int:
    """Poses of args.input through the stream, written as they come; see the module docstring."""
    from ..io import load_camera
    from ..io.captures import require_to_locate
    from ..io.sources import open_source
    from ..locating.stream import Stream
    from ..model.site import Site

    live = bool(args.live)
    controls = {name: getattr(args, name) for name in CONTROL_FLAGS if getattr(args, name, None) is not None}
    if controls and not live:
        raise CaptureError(f"--{next(iter(controls))} sets a camera device's control: only with --live")
    if not live:
        # What is wrong with the input or the camera file is told before any frame is read.
        require_to_locate(args.input, args.camera, args.chip_rate, args.fps)
    source = open_source(
        args.input, fps=args.fps, realtime=args.realtime, timeout=args.timeout, queue=args.queue, **controls
    )
    camera = load_camera(args.camera) if args.camera else None
    site = Site.load(args.site) if getattr(args, "site", None) else None
    if site is not None and getattr(args, "position_sigma", None) is not None:
        site = site.with_position_sigma(args.position_sigma)
    report = sys.stderr if args.out == "-" else sys.stdout
    if live or source.info.controls:
        _describe(source.info, report)
    # A frame with several luminaires in view is solved by ml at sigma_px, whatever the method.
    options = {"sigma_px": args.sigma_px, "points_noise": args.points_noise}
    geometry = args.geometry or ("previous" if live else "own-window")
    stream = Stream(source, camera, site, chip_rate=args.chip_rate, method=args.method, geometry=geometry, **options)
    sink = PoseSink(args.out) if args.out else None
    previous = signal.signal(signal.SIGTERM, _terminate)
    tally, stopped, failure = Tally(), None, None
    count = source.info.count or 0
    try:
        with Progress(f"reading {args.input}", args.quiet or args.out == "-") as progress:
            for streamed in stream:
                if count:
                    progress(stream.frames, count)
                tally.start = streamed.frame.time if tally.start is None else tally.start
                if not streamed.decoded:
                    continue
                tally.add(streamed)
                if sink is not None:
                    sink.write(_row(streamed))
    except KeyboardInterrupt:
        stopped = "interrupted (Ctrl-C)"
    except _Terminated:
        stopped = "terminated (SIGTERM)"
    except SourceError as exc:
        stopped, failure = f"the source failed: {exc}", exc
    finally:
        signal.signal(signal.SIGTERM, previous)
        summary = _summary(stream, source, stopped, tally.poses if sink is None else sink.rows)
        if sink is not None:
            sink.close(summary)
    if stopped is not None:
        print(f"vlcpose: {_where(stream, source, stopped, tally.poses, args.out)}", file=sys.stderr)
        if failure is not None:
            raise failure
        return 130
    if tally.last is None:
        raise _no_pose(stream, source)
    tally.report(stream.locator.tracks, report)
    if live or args.realtime:
        print(
            f"{source.delivered} frames delivered, {source.dropped} dropped by the source's queue,"
            f" {source.missed} missing from its times; latency arrival -> pose median"
            f" {1000 * np.median(tally.latencies):.1f} ms (of the last {len(tally.latencies)} poses)",
            file=report,
        )
    if source.info.count and source.delivered < source.info.count:
        print(
            f"vlcpose: the source ended after {source.delivered} of the {source.info.count} frames it announced"
            " (cut short?)",
            file=sys.stderr,
        )
    if args.out and args.out != "-":
        print(f"wrote {args.out}", file=report)
    return 0


class Tally:
    """What the run reports at its end, counted as the poses come (none of them kept): poses, ok,
    the first fix, the luminaires used per frame, the last pose, the latest latencies."""

    def __init__(self):
        self.start: float | None = None
        self.poses = self.ok = 0
        self.first: tuple | None = None  # (time, used) of the first ok pose
        self.sets: dict[str, int] = {}
        self.last = None
        self.first_time: float | None = None
        self.latencies: deque = deque(maxlen=LATENCIES)

    def add(self, streamed) -> None:
        frame = streamed.frame
        self.poses += 1
        self.first_time = frame.time if self.first_time is None else self.first_time
        if frame.ok:
            self.ok += 1
            self.first = self.first or (frame.time, frame.used)
        key = ",".join(map(str, frame.used)) or "none"
        self.sets[key] = self.sets.get(key, 0) + 1
        self.last = streamed
        self.latencies.append(streamed.latency)

    def report(self, tracks, out) -> None:
        """As `vlcpose locate` reports a capture: each luminaire tracked, the poses, the last."""
        start = self.start or 0.0
        for track in tracks:
            name = "?" if track.luminaire_id is None else track.luminaire_id
            verb = "named" if track.packets == [] and np.isfinite(track.decoded_at) else "decoded"
            when = (
                "never decoded" if not np.isfinite(track.decoded_at) else f"{verb} at {track.decoded_at - start:.2f} s"
            )
            print(
                f"luminaire {name}: {track.status}, {when}, {len(track.packets)} VLC frame(s), seen in"
                f" {len(track.seen)} window(s)",
                file=out,
            )
        located = self.last.located
        if located.luminaire is not None:
            print(
                f"luminaire {located.luminaire_id} decoded from {len(located.packets)} VLC frame(s):"
                f" {np.round(located.luminaire.vertices_world, 3).tolist()} m",
                file=out,
            )
        line = f"{self.poses} poses from {(self.first_time or start) - start:.2f} s, {self.ok} ok"
        if self.first is not None:
            line += f"; first fix at {self.first[0] - start:.2f} s from luminaire(s) {list(self.first[1])}"
        print(line, file=out)
        used = "; ".join(f"{{{key}}} in {n}" for key, n in sorted(self.sets.items()))
        print(f"luminaires used per frame: {used}", file=out)
        print(
            f"last: {format_pose(located.result.pose[-1])} status {located.status[-1]} from"
            f" luminaire(s) {list(self.last.frame.used)}",
            file=out,
        )


def _describe(info, report) -> None:
    rate = "unknown" if info.fps is None else f"{info.fps:g}"
    read_back = ", ".join(f"{name} {value:g}" for name, value in info.controls.items())
    print(
        f"source {info.name} ({info.kind}): {rate} fps" + (f"; camera reads back {read_back}" if read_back else ""),
        file=report,
    )


def _row(streamed) -> dict:
    from ..io import pose_rows

    row = pose_rows(streamed.located)[0]
    row["luminaire_ids"] = list(streamed.frame.used)
    row["latency_ms"] = 1000.0 * streamed.latency
    return row


def _summary(stream, source, stopped, poses) -> dict:
    """The keys a JSON pose file ends with: the luminaires used, how the run ended."""
    found = {t.luminaire_id: t.luminaire for t in stream.locator.tracks if np.isfinite(t.decoded_at)}
    summary: dict = {"luminaires_m": {str(k): v.vertices_world.tolist() for k, v in found.items() if v is not None}}
    if len(found) == 1:
        ((identifier, luminaire),) = found.items()
        summary |= {"luminaire_id": int(identifier), "luminaire_m": luminaire.vertices_world.tolist()}
    summary |= {
        "frames_read": stream.frames,
        "poses_written": poses,
        "dropped": source.dropped,
        "missed": source.missed,
        "stopped": stopped,
    }
    return summary


def _where(stream, source, stopped, poses, out) -> str:
    written = f"; {poses} poses written to {out}" if out else ""
    return f"{stopped} after {stream.frames} frames ({source.delivered} delivered){written}"


def _no_pose(stream, source) -> CaptureError:
    from ..vlc import FRAME_CHIPS

    if not stream.locator.tracks:
        return CaptureError(f"{source.info.name}: no luminaire found in any of its {stream.frames} frames")
    rate = stream.locator.chip_rate
    decoded = [t.decoded_at for t in stream.locator.tracks if np.isfinite(t.decoded_at)]
    if decoded:
        return CaptureError(
            f"{source.info.name}: a luminaire was decoded ({min(decoded):.2f} s) only after the last of its"
            f" {stream.frames} frames that could be solved (with geometry previous a frame is solved at its arrival"
            " from the windows before it): a longer capture, or geometry own-window, gives poses"
        )
    return CaptureError(
        f"{source.info.name}: no VLC frame decoded from its {len(stream.locator.tracks)} luminaire(s) tracked in"
        f" its {stream.frames} frames: at {rate:g} chips/s a VLC frame takes {FRAME_CHIPS / rate:.2f} s, and a"
        f" capture holds a whole one ({FRAME_CHIPS} chips) of a transmitter in view wherever it starts only if it"
        f" lasts {2 * FRAME_CHIPS / rate:.2f} s"
    )
