"""Streams (issue 39): frames per second of each stage of `vlcpose.stream` (read, detect, decode,
solve) on Table III's full frames (1920 x 1200) with four panels in view and on the paper's
1920 x 60 region of interest, the latency from a frame's arrival to its pose, and the peak memory
and time of `vlcpose render` and `vlcpose locate` (child processes) on full-frame captures.

Full frames: `sim.site_render.render_site_frames` of the 3 x 3 grid of panels (`sim.ceiling`)
from a still camera that sees four whole, at 165 fps and 66 chips/s, each transmitter starting a
VLC frame in the first 3 % of its cycle so that one decodes within the capture; the ROI: the
bundled scene's (`paper.demo.default_rendering`), 1500 fps. Each is written to an .npz first (as
it renders, its frames deflated) and streamed three ways: from that file, from a copy with the
frames stored uncompressed, and from the frames held in memory (a camera's raw frames: no
inflate). "read" is the source alone (inflating on its threads); the stages are the Locator's
calls, timed where the locator calls them, on whichever thread (detect: `detect_luminaires` and
the paper's corner detectors, on the Locator's worker thread for full frames; decode: the
transmitter's light, its search and `vlc.decode`; solve: `vlcpose.solve` / `solve_points`);
"stream" is the whole. Latency: the raw frames played in real time (`realtime=True`) with
geometry "previous" (each frame's pose made at its arrival), the median over the frames after
the decode.

    python benchmarks/bench_stream.py --seconds 8 --roi-seconds 4 --memory 12.5 60
    python benchmarks/bench_stream.py --memory 12.5 60 --memory-only   # the peaks alone (some 11 GB of disk)
"""

from __future__ import annotations

import argparse
import functools
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vlcpose.io import write_rendering
from vlcpose.io.sources import open_source
from vlcpose.io.video import VideoWriter
from vlcpose.locating import locator as located_module
from vlcpose.locating.stream import Stream
from vlcpose.model.capture import Capture, iter_npz_frames
from vlcpose.paper.demo import default_rendering
from vlcpose.sim.ceiling import ceiling_scenes, grid_site, luminaires_in_view
from vlcpose.sim.site_render import render_site_frames
from vlcpose.vlc import FRAME_CHIPS

# The locator's calls of each stage, by the names locating/locator.py calls them by.
STAGES = {
    "detect": ("detect_luminaires", "paper_geometry"),
    "decode": ("vertex_brightness", "add_samples", "decode_new", "transmitter_of", "identify", "name_by_site"),
    "solve": ("pose_of_views",),
}


def four_panels(path: Path, seconds: float, seed: int, pose_seed: int | None = None) -> None:
    """Full frames of four panels in view, written to `path` as they render; the camera's pose
    drawn from pose_seed (default seed), the transmitters and the noise from seed."""
    site, camera = grid_site(), ceiling_scenes(1, in_view=1).camera
    draw = 0
    while True:
        scenes = ceiling_scenes(64, in_view=4, seed=(seed if pose_seed is None else pose_seed) + 1000 + draw)
        chosen = [k for k in range(len(scenes)) if luminaires_in_view(camera, site, scenes.poses[k])[0].sum() == 4]
        if chosen:
            pose = scenes.poses[chosen[0]]
            break
        draw += 1
    rate, chip_rate = 165.0, 66.0
    rng = np.random.default_rng(seed)
    periods = FRAME_CHIPS / (chip_rate * (1 + rng.uniform(-0.02, 0.02, len(site.luminaires))))
    rendering = render_site_frames(
        camera,
        site,
        pose,
        np.arange(int(seconds * rate)) / rate,
        chip_rate,
        rates=FRAME_CHIPS / periods,
        starts=rng.uniform(0, 0.03, periods.size) * periods,
        seed=seed,
    )
    write_rendering(rendering.rendering, path)


def write_frames_of(capture: Path, video: Path) -> None:
    """The frames of the .npz `capture` written to the FFV1 `video` as `vlcpose render` writes."""
    frames = iter_npz_frames(capture)
    first = next(frames)
    with VideoWriter(video, first.shape, first.dtype, 165.0) as writer:
        writer.write(first)
        for image in frames:
            writer.write(image)


class StageClock:
    """The seconds spent in the locator's calls of each stage (wrapped where it calls them)."""

    def __init__(self):
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self._saved = {}
        missing = [name for names in STAGES.values() for name in names if not hasattr(located_module, name)]
        if missing:
            # A stage whose calls were renamed would read as taking no time.
            raise SystemExit(f"bench_stream: locating/locator.py no longer calls {missing}: update STAGES")
        for stage, names in STAGES.items():
            for name in names:
                original = getattr(located_module, name)
                self._saved[name] = original
                setattr(located_module, name, self._timed(stage, original))

    def _timed(self, stage, function):
        @functools.wraps(function)
        def timed(*args, **kwargs):
            started = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[stage] += time.perf_counter() - started

        return timed

    def restore(self) -> None:
        for name, original in self._saved.items():
            setattr(located_module, name, original)


def cpu_seconds() -> float:
    """This process's CPU seconds so far, every thread's (FFmpeg's decoding threads included)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def read_rate(path, limit: int | None = None) -> tuple[float, int, float]:
    """(frames/s, frames, CPU ms a frame) of `path`'s source read alone (its first `limit` frames):
    on a shared machine the CPU a frame is the figure that does not depend on the load."""
    started, cpu, count = time.perf_counter(), cpu_seconds(), 0
    with open_source(path) as source:
        for _ in source:
            count += 1
            if limit is not None and count >= limit:
                break
    return count / (time.perf_counter() - started), count, 1000 * (cpu_seconds() - cpu) / max(count, 1)


def stages(path, sigma_px: float | None) -> dict:
    """{stage: frames/s} of a stream of `path` (a file, or a `Capture` in memory), and the whole's."""
    read, count, read_cpu = read_rate(path)
    options = {} if sigma_px is None else {"sigma_px": sigma_px}
    clock = StageClock()
    try:
        started = time.perf_counter()
        run = Stream(path, **options)
        decoded = ok = 0
        for streamed in run:
            decoded += streamed.decoded
            ok += bool(streamed.frame.ok)
        wall = time.perf_counter() - started
    finally:
        clock.restore()
    rates = {"read": read}
    rates |= {stage: count / seconds if seconds else float("inf") for stage, seconds in clock.seconds.items()}
    rates["stream"] = count / wall
    return {"rates": rates, "frames": count, "decoded": decoded, "ok": ok, "read_cpu": read_cpu}


def latency(path, sigma_px: float | None) -> tuple[float, float, int, int]:
    """(median, 90th percentile) seconds arrival -> pose, frames delivered, dropped; `path` (a
    file or a `Capture` in memory: a camera's raw frames) played in real time, each frame solved
    at its arrival (a window detected on the worker meanwhile: `Locator`'s detect_ahead)."""
    options = {} if sigma_px is None else {"sigma_px": sigma_px}
    run = Stream(path, realtime=True, geometry="previous", **options)
    waits = [s.latency for s in run if s.decoded and s.frame.result is not None]
    if not waits:
        return float("nan"), float("nan"), run.source.delivered, run.source.dropped
    return float(np.median(waits)), float(np.percentile(waits, 90)), run.source.delivered, run.source.dropped


def peak(command: list[str]) -> tuple[float, float]:
    """(peak RSS in MB, wall seconds) of a child process running `command`."""
    probe = (
        "import resource, subprocess, sys, time; t = time.perf_counter();"
        " subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL);"
        " print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, time.perf_counter() - t)"
    )
    out = subprocess.run([sys.executable, "-c", probe, *command], check=True, capture_output=True, text=True).stdout
    kilobytes, seconds = out.split()
    return int(kilobytes) / 1024, float(seconds)


def memory(seconds_list, folder: Path) -> list[tuple]:
    """(seconds, (render MB, s), (locate MB, s), MB on disk) of `vlcpose render --full-frames` to
    an .avi (MagicYUV: the cheapest lossless codec to write and read, docs/performance.md) and
    `vlcpose locate` of it, each a child process, for each length; each video is deleted after
    (a 60 s one is some 11 GB)."""
    vlcpose = [sys.executable, "-m", "vlcpose.cli"]
    rows = []
    for seconds in seconds_list:
        video = folder / f"full_{seconds:g}.avi"
        try:
            render = peak(
                [*vlcpose, "render", "--out", str(video), "--full-frames", "--seconds", str(seconds), "--quiet"]
            )
            size = video.stat().st_size / 1e6
            locate = peak([*vlcpose, "locate", str(video), "--quiet", "--out", str(folder / "poses.csv")])
        finally:
            video.unlink(missing_ok=True)
        rows.append((seconds, render, locate, size))
        print(
            f"full frames {seconds:g} s ({size:.0f} MB .avi): render peak {render[0]:.0f} MB in {render[1]:.0f} s;"
            f" locate peak {locate[0]:.0f} MB in {locate[1]:.0f} s",
            flush=True,
        )
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="full-frame capture, s (default 8)")
    parser.add_argument("--roi-seconds", type=float, default=4.0, help="ROI capture, s (default 4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--memory", type=float, nargs="*", default=[], metavar="S", help="render and locate S-second full frames"
    )
    parser.add_argument(
        "--memory-only", action="store_true", help="with --memory: only the peak memory, not the stages"
    )
    parser.add_argument("--no-latency", action="store_true")
    parser.add_argument(
        "--video", action="store_true", help="also read the full frames as an FFV1 .mkv (`vlcpose render`'s video)"
    )
    args = parser.parse_args(argv)
    # The compiled solvers first (cached after one run), so that no stage's time holds a compile.
    subprocess.run([sys.executable, "-m", "vlcpose.precompile"], check=True, capture_output=True)
    if args.memory_only:
        with tempfile.TemporaryDirectory() as folder:
            memory(args.memory, Path(folder))
        return
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        full, roi = folder / "four.npz", folder / "roi.npz"
        started = time.perf_counter()
        four_panels(full, args.seconds, args.seed)
        write_rendering(default_rendering(seed=args.seed + 1, seconds=args.roi_seconds, roi=True), roi)
        print(f"rendered the two captures in {time.perf_counter() - started:.0f} s (indicative: a shared machine)")
        for label, path, sigma in (
            ("full frames 1920 x 1200, 4 panels, 165 fps", full, None),
            ("ROI 1920 x 60 + key frame, 1500 fps", roi, 0.05),
        ):
            # From the file (inflating as it streams), from the file stored without deflate, then
            # from frames already in memory, as a camera's driver hands them over: the rate the
            # locating allows.
            held = Capture.load(path)
            stored = folder / f"stored_{path.name}"
            held.save(stored, deflate=False)
            for origin, source in (("file", path), ("file stored", stored), ("raw, in memory", held)):
                got = stages(source, sigma)
                rates = "  ".join(f"{k} {v:7.0f}" for k, v in got["rates"].items())
                print(f"{label}, {origin}: {got['frames']} frames, {got['decoded']} after the decode, {got['ok']} ok")
                print(f"  frames/s  {rates}")
                print(f"  read: {got['read_cpu']:.1f} ms of CPU a frame (every thread of the reader's)")
            stored.unlink()
            if not args.no_latency:
                median, p90, delivered, dropped = latency(held, sigma)
                print(
                    f"  raw frames played in real time, geometry previous: latency arrival -> pose median"
                    f" {1000 * median:.2f} ms (90 % {1000 * p90:.2f} ms);"
                    f" {delivered} frames delivered, {dropped} dropped"
                )
            del held, source
        if args.video:
            video = folder / "four.mkv"
            write_frames_of(full, video)
            rate, count, cpu = read_rate(video)
            print(f"full frames as FFV1 .mkv: read {rate:.0f} frames/s, {cpu:.1f} ms of CPU a frame ({count} frames)")
        memory(args.memory, folder)
    print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
