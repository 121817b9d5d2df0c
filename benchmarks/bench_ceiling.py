"""A ceiling of luminaires (issue 28, item 4): accuracy from the corners of 1, 2 and 4 panels in
view against the Cramer-Rao bound of that set, and the not-ok fraction.

Seeded: the scenes of k luminaires in view are `sim.ceiling.ceiling_scenes(n, in_view=k,
seed=seed + k)` (a 3 x 3 grid of 60 x 60 cm panels, 1.2 m apart centre to centre, at 3 m in the
5 m x 5 m room; Table III's camera 0.5-1.5 m high, its axis within 20 degrees of straight up),
their corner noise 0.5 px drawn from seed + 100 + k. Each scene is solved by `solve_points` from
the corners of the luminaires it sees whole (every other corner a NaN row), at sigma_px = 0.5.

    python benchmarks/bench_ceiling.py --scenes 2000 --seed 0
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vlcpose import rotation, solve_points
from vlcpose.point_bound import crlb_points
from vlcpose.sim.ceiling import ceiling_scenes
from vlcpose.uncertainty import position_rms, rotation_rms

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
        rows.append({
            "k": k, "n": len(made), "ok": int(ok.sum()),
            "position_rms": float(np.sqrt(np.mean(position_error[ok] ** 2))),
            "position_bound": float(np.sqrt(np.mean(position_rms(bound[ok]) ** 2))),
            "rotation_rms": float(np.sqrt(np.mean(angle_error[ok] ** 2))),
            "rotation_bound": float(np.sqrt(np.mean(rotation_rms(bound[ok]) ** 2))),
            "not_ok": float(np.mean(~ok)), "statuses": dict(zip(statuses.tolist(), counts.tolist())),
            "poses_per_s": len(made) / seconds,
        })
    return rows


def print_accuracy(rows: list[dict], seed: int) -> None:
    print(f"accuracy from points (seed {seed}; sigma {SIGMA_PX} px; RMS over the ok scenes, the bound's RMS over"
          " the same scenes)")
    print(f"{'in view':>7s} {'scenes':>6s} {'pos RMS (cm)':>12s} {'bound (cm)':>10s} {'ratio':>5s}"
          f" {'rot RMS (deg)':>13s} {'bound (deg)':>11s} {'ratio':>5s} {'not ok':>7s}  statuses")
    for r in rows:
        print(f"{r['k']:7d} {r['n']:6d} {100 * r['position_rms']:12.3f} {100 * r['position_bound']:10.3f}"
              f" {r['position_rms'] / r['position_bound']:5.2f} {np.degrees(r['rotation_rms']):13.4f}"
              f" {np.degrees(r['rotation_bound']):11.4f} {r['rotation_rms'] / r['rotation_bound']:5.2f}"
              f" {r['not_ok']:7.2%}  {r['statuses']}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=2000, help="scenes per count of luminaires in view")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print_accuracy(accuracy(args.scenes, args.seed), args.seed)


if __name__ == "__main__":
    main()
