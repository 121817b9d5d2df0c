"""A ceiling of luminaires (issue 28, item 4): accuracy from the corners of 1, 2 and 4 panels in
view against the Cramer-Rao bound of that set, and the not-ok fraction.

Seeded: the scenes of k luminaires in view are `sim.ceiling.ceiling_scenes(n, in_view=k,
seed=seed + k)` (a 3 x 3 grid of 60 x 60 cm panels, 1.2 m apart centre to centre, at 3 m in the
5 m x 5 m room; Table III's camera 0.5-1.5 m high, its axis within 20 degrees of straight up),
their corner noise 0.5 px drawn from seed + 100 + k. Each scene is solved by `solve_points` from
the corners of the luminaires it sees whole (every other corner a NaN row), at sigma_px = 0.5.

Then the pipeline (`--captures`, 0 to skip it): static cameras drawn by the same rule that see 4
panels whole, rendered by `sim.site_render.render_site` (each transmitter's phase and clock error,
within 2 %, its own draw from seed + capture) and located by `ceiling.locate_site`, as the paper's
receiver runs: a 1500 fps region of interest (the band of rows holding every transmitter in view,
chip rate 600/s) and full frames at 165 fps (66 chips/s). Times are from the capture's start to
the first ok pose and to the first ok pose from all four panels. These timings depend on the VLC
timing, not the pixel count, so those captures use Table III's camera binned 4 x 4 (480 x 300,
the same field of view: its 1920 x 1200 frames would need 5 GB a capture). Frames per second of
`locate_site` are measured on Table III's camera itself, full frames, four panels in view, over
`--fps-frames` frames whose transmitters all begin a VLC frame in the first 3 % of their cycle,
so that one VLC frame decodes (the rest of the time goes the same way per frame).

    python benchmarks/bench_ceiling.py --scenes 2000 --captures 6 --seed 0
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vlcpose import Camera, solve_points
from vlcpose.estimation.bounds import crlb_points, position_rms, rotation_rms
from vlcpose.locating.ceiling import locate_site
from vlcpose.model import rotation
from vlcpose.sim.ceiling import ceiling_scenes, grid_site, luminaires_in_view
from vlcpose.sim.site_render import render_site, transmitter_band
from vlcpose.vlc import FRAME_CHIPS
from vlcpose.vlc.receiver import MAX_CLOCK_ERROR

SIGMA_PX = 0.5
COUNTS = (1, 2, 4)


def accuracy(scenes: int, seed: int) -> list[dict]:
    """One row per count of luminaires in view: errors, bound, statuses."""
    rows = []
    for k in COUNTS:
        made = ceiling_scenes(scenes, in_view=k, seed=seed + k)
        rng = np.random.default_rng(seed + 100 + k)
        noisy = made.pixels + rng.normal(0.0, SIGMA_PX, made.pixels.shape)
        started = time.perf_counter()
        result = solve_points(noisy, made.camera, made.world, sigma_px=SIGMA_PX)
        seconds = time.perf_counter() - started
        seen = np.repeat(made.in_view, 4, axis=1)
        bound = crlb_points(made.camera, made.world, made.poses, SIGMA_PX, seen)
        ok = result.ok
        position_error = np.linalg.norm(result.pose.position - made.poses.position, axis=1)
        angle_error = rotation.angle_between(result.pose.rotation, made.poses.rotation)
        statuses, counts = np.unique(result.status, return_counts=True)
        rows.append(
            {
                "k": k,
                "n": len(made),
                "ok": int(ok.sum()),
                "position_rms": float(np.sqrt(np.mean(position_error[ok] ** 2))),
                "position_bound": float(np.sqrt(np.mean(position_rms(bound[ok]) ** 2))),
                "rotation_rms": float(np.sqrt(np.mean(angle_error[ok] ** 2))),
                "rotation_bound": float(np.sqrt(np.mean(rotation_rms(bound[ok]) ** 2))),
                "not_ok": float(np.mean(~ok)),
                "statuses": dict(zip(statuses.tolist(), counts.tolist())),
                "poses_per_s": len(made) / seconds,
            }
        )
    return rows


def print_accuracy(rows: list[dict], seed: int) -> None:
    print(
        f"accuracy from points (seed {seed}; sigma {SIGMA_PX} px; RMS over the ok scenes, the bound's RMS over"
        " the same scenes)"
    )
    print(
        f"{'in view':>7s} {'scenes':>6s} {'pos RMS (cm)':>12s} {'bound (cm)':>10s} {'ratio':>5s}"
        f" {'rot RMS (deg)':>13s} {'bound (deg)':>11s} {'ratio':>5s} {'not ok':>7s}  statuses"
    )
    for r in rows:
        print(
            f"{r['k']:7d} {r['n']:6d} {100 * r['position_rms']:12.3f} {100 * r['position_bound']:10.3f}"
            f" {r['position_rms'] / r['position_bound']:5.2f} {np.degrees(r['rotation_rms']):13.4f}"
            f" {np.degrees(r['rotation_bound']):11.4f} {r['rotation_rms'] / r['rotation_bound']:5.2f}"
            f" {r['not_ok']:7.2%}  {r['statuses']}"
        )


def _binned(camera: Camera, factor: int) -> Camera:
    """The camera's sensor read in factor x factor bins: the same field of view."""
    return Camera(
        camera.fx / factor,
        camera.fy / factor,
        (camera.cx + 0.5) / factor - 0.5,
        (camera.cy + 0.5) / factor - 0.5,
        camera.width // factor,
        camera.height // factor,
    )


def _four_in_view(count: int, seed: int, cameras) -> list:
    """Poses that see 4 panels whole with every camera of `cameras`."""
    site, poses = grid_site(), []
    draw = 0
    while len(poses) < count:
        scenes = ceiling_scenes(4 * count, in_view=4, seed=seed + 1000 + draw)
        draw += 1
        for k in range(len(scenes)):
            pose = scenes.poses[k]
            if all(luminaires_in_view(c, site, pose)[0].sum() == 4 for c in cameras) and len(poses) < count:
                poses.append(pose)
    return poses


def first_fixes(captures: int, seed: int) -> dict:
    """{mode: (times to the first fix (C,), to the fix from all four (C,))} in seconds."""
    site, camera = grid_site(), ceiling_scenes(1, in_view=1).camera
    binned = _binned(camera, 4)
    out = {}
    for mode, rate in (("roi 1500 fps", 1500.0), ("full 165 fps", 165.0)):
        chip_rate = rate / 2.5
        # Two VLC frames at the slowest clock locate_site reckons with: every transmitter's first
        # whole frame is then received, and used, within the capture.
        seconds = 2 * FRAME_CHIPS / (chip_rate * (1 - MAX_CLOCK_ERROR)) + 2 / rate
        times = np.arange(int(seconds * rate)) / rate
        first, every = [], []
        for k, pose in enumerate(_four_in_view(captures, seed, (camera, binned))):
            four = set(np.array(list(site.luminaires))[luminaires_in_view(binned, site, pose)[0][0]].tolist())
            roi = transmitter_band(binned, site, pose) if rate > 1000 else None
            rendered = render_site(binned, site, pose, times, chip_rate, roi=roi, seed=seed + k)
            located = locate_site(rendered.capture)
            ok = located.ok
            all_four = ok & np.array([four <= set(u) for u in located.used])
            first.append(located.times[np.flatnonzero(ok)[0]] if ok.any() else np.nan)
            every.append(located.times[np.flatnonzero(all_four)[0]] if all_four.any() else np.nan)
        out[mode] = (np.array(first), np.array(every))
    return out


def locate_speed(frames: int, seed: int) -> tuple[float, int, int]:
    """(frames per second of locate_site, frames, luminaires used in the last frame) on Table
    III's full frames with four panels in view."""
    site, camera = grid_site(), ceiling_scenes(1, in_view=1).camera
    pose = _four_in_view(1, seed, (camera,))[0]
    rate, chip_rate = 165.0, 66.0
    rng = np.random.default_rng(seed)
    periods = FRAME_CHIPS / (chip_rate * (1 + rng.uniform(-0.02, 0.02, len(site.luminaires))))
    rendered = render_site(
        camera,
        site,
        pose,
        np.arange(frames) / rate,
        chip_rate,
        rates=FRAME_CHIPS / periods,
        starts=rng.uniform(0, 0.03, periods.size) * periods,
        seed=seed,
    )
    started = time.perf_counter()
    located = locate_site(rendered.capture)
    seconds = time.perf_counter() - started
    return frames / seconds, frames, len(located.used[-1])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=2000, help="scenes per count of luminaires in view")
    parser.add_argument(
        "--captures",
        type=int,
        default=6,
        help="rendered captures per mode for the times to a fix (0: skip the pipeline)",
    )
    parser.add_argument(
        "--fps-frames",
        type=int,
        default=1100,
        help="Table III full frames for the speed of locate (2.3 MB each in memory)",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.scenes:
        print_accuracy(accuracy(args.scenes, args.seed), args.seed)
    if not args.captures:
        return
    print(
        f"times from the capture's start (s), {args.captures} static cameras with 4 panels whole in view"
        f" (seed {args.seed}; 480 x 300 binned Table III camera):"
    )
    for mode, (first, every) in first_fixes(args.captures, args.seed).items():
        print(
            f"  {mode}: first fix median {np.nanmedian(first):.2f}, max {np.nanmax(first):.2f};"
            f" fix from all four median {np.nanmedian(every):.2f}, max {np.nanmax(every):.2f}"
            f" ({int(np.isnan(every).sum())} of {every.size} captures without one)"
        )
    fps, frames, used = locate_speed(args.fps_frames, args.seed)
    print(
        f"locate_site, Table III full frames (1920 x 1200), 4 panels in view: {fps:.0f} frames/s over {frames}"
        f" frames (the last frame's pose from {used} luminaires)"
    )


if __name__ == "__main__":
    main()
