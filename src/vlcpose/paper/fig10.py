"""The paper's experiment (Fig. 10): the receiver at its surveyed positions under the four-LED
array, located from the rendered images, against the paper's figures (`PAPER_FIG10`)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from ..estimation.solving import solve
from ..sim import observe
from ..sim.paper import EXPERIMENT_SIGMA_PX, experiment_scenes, surveyed


def experiment(repeats: int, seed: int) -> dict[str, dict[str, np.ndarray]]:
    """Fig. 10: the nine points, same height (basic V-P4L) and different heights (V-P4L-DH, 10 deg).

    Returns per case the true and estimated positions of the first repetition and the errors
    (cm) of all repetitions, (repeats, 9)."""
    out = {}
    for case, tilted, method in (("same height", False, "vp4l-basic"), ("different heights", True, "vp4l-dh")):
        scenes = experiment_scenes(tilted, repeats, seed + (1 if tilted else 0))
        luminaire = surveyed(scenes.luminaire, seed + 10 + (1 if tilted else 0))
        points = observe(scenes.pixels, EXPERIMENT_SIGMA_PX, 1, seed=seed + 20 + (1 if tilted else 0))
        options: dict[str, Any] = {"room_height": 1.75} if tilted else {}  # solve's keywords
        result = solve(points, scenes.camera, luminaire, method=method, max_reprojection=1e9, **options)
        errors = 100 * np.linalg.norm(result.pose.position - scenes.poses.position, axis=1).reshape(repeats, 9)
        out[case] = {"truth": scenes.poses.position[:9], "estimate": result.pose.position[:9], "errors": errors}
    return out


PAPER_FIG10 = {"same height": (2.73, 4.56, 0.60), "different heights": (2.95, 4.42, 1.51)}


def write_experiment(data, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [
        "# Fig. 10: experiment (Table III camera, 40 cm four-LED array at 175 cm, receivers at 27 cm)",
        "",
        "| case | mean (cm) | max (cm) | min (cm) | paper mean / max / min (cm) | mean over all repetitions (cm) |",
        "|---|---|---|---|---|---|",
    ]
    with open(out / "fig10.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["case", "point", "true_x_cm", "true_y_cm", "estimated_x_cm", "estimated_y_cm", "error_cm"])
        for case, d in data.items():
            for k in range(9):
                writer.writerow(
                    [
                        case,
                        k + 1,
                        *(f"{100 * v:.3f}" for v in d["truth"][k, :2]),
                        *(f"{100 * v:.3f}" for v in d["estimate"][k, :2]),
                        f"{d['errors'][0, k]:.3f}",
                    ]
                )
            first = d["errors"][0]
            paper = " / ".join(f"{v:.2f}" for v in PAPER_FIG10[case])
            lines.append(
                f"| {case} | {first.mean():.2f} | {first.max():.2f} | {first.min():.2f} | {paper} |"
                f" {d['errors'].mean():.2f} |"
            )
    repeats = next(iter(data.values()))["errors"].shape[0]
    lines += [
        "",
        f"The first three columns are one run of the nine points, as the paper's; the last is the mean"
        f" over {repeats} repetitions of the nine.",
    ]
    (out / "fig10.md").write_text("\n".join(lines) + "\n")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
    for ax, (case, d) in zip(axes, data.items()):
        ax.plot(100 * d["truth"][:, 0], 100 * d["truth"][:, 1], "o", mfc="none", mec="red", label="reference points")
        ax.plot(100 * d["estimate"][:, 0], 100 * d["estimate"][:, 1], "x", color="blue", label="estimated points")
        ax.set_title(case)
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.set_xlim(-2, 52)
        ax.set_ylim(-2, 52)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=9)
    fig.suptitle("Fig. 10: localisation results")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(out / "fig10.png", dpi=110)
    plt.close(fig)
