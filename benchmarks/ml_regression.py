"""The maximum-likelihood solver's results on bench_accuracy's seeded scenes, saved or compared
with a saved run: the check that a change to the solver's code leaves its numbers unchanged.

Run: python benchmarks/ml_regression.py save BEFORE.npz [--scenes 10000]
     python benchmarks/ml_regression.py compare BEFORE.npz
Each of bench_accuracy's conditions is solved as one batch and scene by scene, and so are two
conditions it lacks: a distorted camera and a known camera height; the truth-started refinement
(`ml.maximum_likelihood`, bench_accuracy's oracle) too. `compare` prints, per run, how many
statuses differ and the largest relative differences: position over the camera's distance from
the origin, rotation entries, covariance entries over the scene's largest entry.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from bench_accuracy import conditions  # noqa: E402

import vlcpose  # noqa: E402
from vlcpose.sim import observe, random_scenes, table2_camera, table2_luminaire  # noqa: E402
from vlcpose.solvers.optim import ml  # noqa: E402

_FIELDS = ("status", "rotation", "position", "alternative_position", "covariance")


def _cases(count: int):
    """(name, scenes, points, sigma, options) of every condition."""
    for index, (label, camera, luminaire, sigma, keywords) in enumerate(conditions()):
        seed = 1000 * index
        scenes = random_scenes(count, camera, luminaire, seed=seed, **keywords)
        yield label, scenes, observe(scenes.pixels, sigma, 1, seed=seed + 1), sigma, {}
    distorted = vlcpose.Camera(800, 790, 330, 235, 640, 480, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    scenes = random_scenes(count, distorted, table2_luminaire(0.4, 20), seed=90_000)
    yield "distorted camera, tilt 20, 1 px", scenes, observe(scenes.pixels, 1.0, 1, seed=90_001), 1.0, {}
    scenes = random_scenes(count, table2_camera(), table2_luminaire(0.4, 20), seed=91_000)
    yield (
        "camera height known, tilt 20, 0.45 px",
        scenes,
        observe(scenes.pixels, 0.45, 1, seed=91_001),
        0.45,
        {"camera_height": scenes.poses.position[:, 2]},
    )


def _result_arrays(result) -> dict:
    return {
        "status": np.asarray(result.status).astype(str),
        "rotation": result.pose.rotation,
        "position": result.pose.position,
        "alternative_position": result.alternative.position,
        "covariance": result.covariance,
    }


def run(count: int) -> dict:
    """Every case's batch, single-scene and oracle results, keyed `case/path/field`."""
    out = {}
    for name, scenes, points, sigma, options in _cases(count):
        batch = vlcpose.solve(points, scenes.camera, scenes.luminaire, sigma_px=sigma, **options)
        for field, value in _result_arrays(batch).items():
            out[f"{name}/batch/{field}"] = value
        singles = []
        for i in range(len(points)):
            one = {k: (v[i] if np.ndim(v) == 1 and k == "camera_height" else v) for k, v in options.items()}
            singles.append(
                _result_arrays(vlcpose.solve(points[i], scenes.camera, scenes.luminaire, sigma_px=sigma, **one))
            )
        for field in _FIELDS:
            out[f"{name}/single/{field}"] = np.stack([s[field] for s in singles])
        truth = (scenes.poses.rotation[:, None].copy(), scenes.poses.position[:, None].copy())
        rotation, position, _, _, covariance, codes = ml.maximum_likelihood(
            truth, points, scenes.camera, scenes.luminaire.vertices_world, sigma, 1e-6
        )
        out[f"{name}/oracle/status"] = codes.astype(str)
        out[f"{name}/oracle/rotation"], out[f"{name}/oracle/position"] = rotation, position
        out[f"{name}/oracle/covariance"] = covariance
        print(f"{name}: done", file=sys.stderr, flush=True)
    return out


def _relative(a, b, field):
    """Largest difference of a from b over the scenes, relative as the module docstring says;
    +inf where one is NaN and the other is not."""
    if field.endswith("position"):
        scale = np.linalg.norm(b, axis=-1)
        gap = np.linalg.norm(a - b, axis=-1)
    elif field == "rotation":
        scale, gap = 1.0, np.abs(a - b).max(axis=(-2, -1))
    else:
        scale, gap = np.abs(b).max(axis=(-2, -1)), np.abs(a - b).max(axis=(-2, -1))
    relative = gap / scale
    both_nan = np.isnan(a).all(axis=tuple(range(1, a.ndim))) & np.isnan(b).all(axis=tuple(range(1, b.ndim)))
    relative = np.where(both_nan, 0.0, relative)
    return float(np.max(np.where(np.isnan(relative), np.inf, relative), initial=0.0))


def compare(before: dict, after: dict) -> bool:
    """Prints each run's status mismatches and largest relative pose differences; whether all
    statuses agree and every difference is within 1e-9."""
    same = True
    runs = sorted({key.rsplit("/", 1)[0] for key in before})
    for run_name in runs:
        statuses = before[f"{run_name}/status"] != after[f"{run_name}/status"]
        gaps = {}
        for field in ("rotation", "position", "alternative_position", "covariance"):
            key = f"{run_name}/{field}"
            if key in before:
                # Scenes whose status changed are counted apart, not in the pose differences.
                kept = ~statuses
                gaps[field] = _relative(after[key][kept], before[key][kept], field)
        worst = max(gaps.values())
        same &= not statuses.any() and worst <= 1e-9
        print(
            f"{run_name:60s} status mismatches {int(statuses.sum()):4d}  "
            + "  ".join(f"{field} {gap:.1e}" for field, gap in gaps.items())
        )
        for i in np.flatnonzero(statuses)[:5]:
            print(f"    scene {i}: {before[f'{run_name}/status'][i]} -> {after[f'{run_name}/status'][i]}")
    return same


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("save", "compare"))
    parser.add_argument("file")
    parser.add_argument("--scenes", type=int, default=10_000)
    args = parser.parse_args()
    if args.action == "save":
        np.savez_compressed(args.file, scenes=args.scenes, **run(args.scenes))
        return 0
    before = dict(np.load(args.file))
    after = run(int(before.pop("scenes")))
    return 0 if compare(before, after) else 1


if __name__ == "__main__":
    sys.exit(main())
