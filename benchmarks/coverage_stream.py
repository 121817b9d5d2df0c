"""How honest the covariance of a stream's poses is over camera poses (issue 39, item 5): for each
seed, bench_stream.py's full frames of four panels in view, a camera pose of the seed's own,
located by the Locator (own-window geometry) at its default (several luminaires' covariance at
the noise their fit's residuals show) and with `points_noise="sigma_px"` (at 0.1 px). Each
window's ok pose is scored once against the capture's truth: NEES (6 dof: rotation perturbation
and position; 3: position) and whether it falls within the 95 % ellipsoid. At the residuals'
noise of 16 corners the error is a t of 26 degrees of freedom: NEES means 6 and 3, 93 % and 94 %
within the chi-square's 95 % ellipsoids (docs/conventions.md, "Uncertainty").

    python benchmarks/coverage_stream.py --seeds 0-5
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).parent))

from bench_stream import four_panels  # noqa: E402

from vlcpose.locating.locator import Locator  # noqa: E402
from vlcpose.model.capture import iter_npz_frames, read_npz_header  # noqa: E402

CHI2_95 = {3: 7.814727903251178, 6: 12.591587243743977}
NOISES = ("residuals", "sigma_px")


def scores(path: Path) -> dict:
    """Per points_noise: (W, 2) NEES (6 dof, 3 dof) of each window's ok pose of the capture."""
    head = read_npz_header(path)
    out: dict = {noise: [] for noise in NOISES}
    locators = {n: Locator(head.camera, chip_rate=head.chip_rate, points_noise=n) for n in NOISES}
    frames: dict = {n: [] for n in NOISES}
    for index, (time, image) in enumerate(zip(head.times, iter_npz_frames(path))):
        for noise, locator in locators.items():
            frames[noise] += locator.push(index, float(time), image)
    for noise, locator in locators.items():
        seen = set()
        for frame in frames[noise] + locator.finish():
            result = frame.result
            if result is None or str(frame.status) != "ok" or id(result) in seen or len(frame.used) < 2:
                continue
            seen.add(id(result))
            truth = head.truth[frame.index]
            omega = Rotation.from_matrix(result.pose.rotation @ truth.rotation.T).as_rotvec()
            error = np.concatenate((omega, result.pose.position - truth.position))
            covariance = result.covariance
            whole = float(error @ np.linalg.solve(covariance, error))
            position = float(error[3:] @ np.linalg.solve(covariance[3:, 3:], error[3:]))
            out[noise].append((whole, position))
    return {noise: np.array(rows).reshape(-1, 2) for noise, rows in out.items()}


def _seeds(text: str) -> list[int]:
    low, _, high = text.partition("-")
    return list(range(int(low), int(high or low) + 1))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-5", help="camera poses, e.g. 0-5 (default)")
    parser.add_argument("--seconds", type=float, default=7.0, help="each capture's length (default 7 s)")
    args = parser.parse_args(argv)
    every: dict = {noise: [] for noise in NOISES}
    print(f"{'seed':>4s} {'noise':>9s} {'poses':>5s} {'NEES 6':>7s} {'NEES 3':>7s} {'in 95 % (6)':>11s} {'(3)':>5s}")
    with tempfile.TemporaryDirectory() as folder:
        for seed in _seeds(args.seeds):
            path = Path(folder) / f"capture_{seed}.npz"
            four_panels(path, args.seconds, seed, pose_seed=seed)
            for noise, rows in scores(path).items():
                every[noise].append(rows)
                _line(str(seed), noise, rows)
            path.unlink()
    for noise in NOISES:
        _line("all", noise, np.concatenate(every[noise]))


def _line(label: str, noise: str, rows: np.ndarray) -> None:
    if not len(rows):
        print(f"{label:>4s} {noise:>9s} {0:5d}")
        return
    inside = [np.mean(rows[:, k] <= CHI2_95[dof]) for k, dof in enumerate((6, 3))]
    print(
        f"{label:>4s} {noise:>9s} {len(rows):5d} {rows[:, 0].mean():7.2f} {rows[:, 1].mean():7.2f}"
        f" {inside[0]:11.3f} {inside[1]:5.3f}",
        flush=True,
    )


if __name__ == "__main__":
    main()
