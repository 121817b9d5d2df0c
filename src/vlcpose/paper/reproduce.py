"""`vlcpose reproduce`: the paper's Figs. 3-8 and 10 as plots, CSV and Markdown tables.

Every point is a seeded Monte Carlo run of the Table II scenario (sim.scenes) with the paper's
noise processing (2 px per image unless the figure varies it, averaged over 20 images). The
curves are the paper's: basic V-P4L ("V-P4L-SH") and V-P4L-DH, each for 2D localisation (camera
height known) and 3D, and the baselines P4L and eCA-RSSR (baselines/). docs/reproduction.md
states the modelling choices and compares every claim of the paper's text with these numbers.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..estimation.solving import solve
from ..sim import observe, orientation_errors, random_scenes, table2_luminaire
from ..sim.paper import occluded_observation
from .baselines import EcaRssrModel, ecarssr_positions, p4l_poses, received_power
from .fig10 import experiment, write_experiment

SIGMA_PX = 2.0
IMAGES = 20
TILTS = np.arange(0.0, 41.0, 5.0)
WIDTHS = np.round(np.arange(0.2, 1.01, 0.1), 2)
NOISES = np.arange(0.0, 4.01, 0.5)
DH_TILT = 20.0
BASE_WIDTH = 0.40
ALL = ("fig3a", "fig3b", "fig4", "fig5", "fig6", "fig7", "fig8", "fig10")


@dataclass(frozen=True)
class Point:
    """Mean errors of one curve at one x: position (cm) and per-axis orientation (deg)."""

    position_cm: float
    orientation_deg: tuple[float, float, float]
    failures: int
    runs: int


def _summary(position, rotation_errors, runs) -> Point:
    """Means over the runs with a finite position; rotation_errors (N, 3) radians, or None for a
    method that gives no orientation."""
    finite = np.isfinite(position)
    if not finite.any():
        return Point(np.nan, (np.nan,) * 3, runs, runs)
    mean = np.full(3, np.nan) if rotation_errors is None else np.degrees(rotation_errors[finite].mean(axis=0))
    angles = (float(mean[0]), float(mean[1]), float(mean[2]))
    return Point(float(100 * position[finite].mean()), angles, int(np.sum(~finite)), runs)


def _pose_point(result, scenes) -> Point:
    error = np.linalg.norm(result.pose.position - scenes.poses.position, axis=1)
    return _summary(error, orientation_errors(result.pose, scenes.poses), len(scenes))


def simulate_point(
    width, tilt, sigma_px, runs, seed, occluded=False, baselines=True, scene_options=None
) -> dict[str, Point]:
    """Every curve at one condition of Table II. scene_options: keywords of
    `vlcpose.sim.random_scenes` (the receiver rule: height_range, aim_offset_deg, margin_px)."""
    luminaire = table2_luminaire(width, tilt)
    scenes = random_scenes(runs, luminaire=luminaire, seed=seed, **(scene_options or {}))
    height = scenes.poses.position[:, 2]
    if occluded:
        points, lines = occluded_observation(scenes, sigma_px, IMAGES, seed + 1)
    else:
        points, lines = observe(scenes.pixels, sigma_px, IMAGES, seed=seed + 1), None
    loose = {"max_reprojection": 1e9, "edge_lines": lines}
    curves = {
        "V-P4L-SH 2D": solve(points, scenes.camera, luminaire, method="vp4l-basic", camera_height=height, **loose),
        "V-P4L-SH 3D": solve(points, scenes.camera, luminaire, method="vp4l-basic", **loose),
        "V-P4L-DH 2D": solve(points, scenes.camera, luminaire, method="vp4l-dh", camera_height=height, **loose),
        "V-P4L-DH 3D": solve(points, scenes.camera, luminaire, method="vp4l-dh", **loose),
    }
    out = {name: _pose_point(result, scenes) for name, result in curves.items()}
    if baselines:
        observed = observe(scenes.pixels, sigma_px, IMAGES, seed=seed + 1)
        p4l, _ = p4l_poses(observed, scenes.camera, luminaire, seed + 2)
        out["P4L"] = _pose_point(p4l, scenes)
        model = EcaRssrModel()
        power = received_power(scenes.poses, luminaire, model, seed + 3)
        positions = ecarssr_positions(power, observed, scenes.camera, luminaire, model)
        error = np.linalg.norm(positions - scenes.poses.position, axis=1)
        out["eCA-RSSR"] = _summary(error, None, runs)
    return out


@dataclass(frozen=True)
class Figure:
    name: str
    title: str
    x_label: str
    xs: np.ndarray
    metric: str  # "position" or "orientation"
    curves: tuple[tuple[str, str], ...]  # (label, key of the curve in a case)
    cases: tuple[str, ...]  # which simulated series ("SH", "DH", "tilt", "occluded")


FIGURES = {
    "fig3a": Figure(
        "fig3a",
        "Fig. 3(a): E_P vs tilt, width 40 cm",
        "tilt angle (deg)",
        TILTS,
        "position",
        (
            ("V-P4L-SH 2D", "tilt:V-P4L-SH 2D"),
            ("V-P4L-SH 3D", "tilt:V-P4L-SH 3D"),
            ("V-P4L-DH 2D", "tilt:V-P4L-DH 2D"),
            ("V-P4L-DH 3D", "tilt:V-P4L-DH 3D"),
        ),
        ("tilt",),
    ),
    "fig3b": Figure(
        "fig3b",
        "Fig. 3(b): E_P vs tilt, p2 occluded",
        "tilt angle (deg)",
        TILTS,
        "position",
        (
            ("V-P4L-SH 2D", "occluded:V-P4L-SH 2D"),
            ("V-P4L-SH 3D", "occluded:V-P4L-SH 3D"),
            ("V-P4L-DH 2D", "occluded:V-P4L-DH 2D"),
            ("V-P4L-DH 3D", "occluded:V-P4L-DH 3D"),
        ),
        ("occluded",),
    ),
    "fig4": Figure(
        "fig4",
        "Fig. 4: E_O vs tilt, width 40 cm",
        "tilt angle (deg)",
        TILTS,
        "orientation",
        (
            ("V-P4L-SH 2D", "tilt:V-P4L-SH 2D"),
            ("V-P4L-SH 3D", "tilt:V-P4L-SH 3D"),
            ("V-P4L-DH 2D", "tilt:V-P4L-DH 2D"),
            ("V-P4L-DH 3D", "tilt:V-P4L-DH 3D"),
        ),
        ("tilt",),
    ),
    "fig5": Figure(
        "fig5",
        "Fig. 5: E_P vs width (DH: tilt 20 deg)",
        "width (cm)",
        WIDTHS,
        "position",
        (
            ("SH: V-P4L", "width-SH:V-P4L-SH 3D"),
            ("SH: P4L", "width-SH:P4L"),
            ("SH: eCA-RSSR", "width-SH:eCA-RSSR"),
            ("DH: V-P4L", "width-DH:V-P4L-DH 3D"),
            ("DH: P4L", "width-DH:P4L"),
            ("DH: eCA-RSSR", "width-DH:eCA-RSSR"),
        ),
        ("width-SH", "width-DH"),
    ),
    "fig6": Figure(
        "fig6",
        "Fig. 6: E_O vs width (DH: tilt 20 deg)",
        "width (cm)",
        WIDTHS,
        "orientation",
        (
            ("SH: V-P4L", "width-SH:V-P4L-SH 3D"),
            ("SH: P4L", "width-SH:P4L"),
            ("DH: V-P4L", "width-DH:V-P4L-DH 3D"),
            ("DH: P4L", "width-DH:P4L"),
        ),
        ("width-SH", "width-DH"),
    ),
    "fig7": Figure(
        "fig7",
        "Fig. 7: E_P vs image noise (width 40 cm; DH: tilt 20 deg)",
        "noise sigma_n (px)",
        NOISES,
        "position",
        (
            ("SH: V-P4L", "noise-SH:V-P4L-SH 3D"),
            ("SH: P4L", "noise-SH:P4L"),
            ("SH: eCA-RSSR", "noise-SH:eCA-RSSR"),
            ("DH: V-P4L", "noise-DH:V-P4L-DH 3D"),
            ("DH: P4L", "noise-DH:P4L"),
            ("DH: eCA-RSSR", "noise-DH:eCA-RSSR"),
        ),
        ("noise-SH", "noise-DH"),
    ),
    "fig8": Figure(
        "fig8",
        "Fig. 8: E_O vs image noise (width 40 cm; DH: tilt 20 deg)",
        "noise sigma_n (px)",
        NOISES,
        "orientation",
        (
            ("SH: V-P4L", "noise-SH:V-P4L-SH 3D"),
            ("SH: P4L", "noise-SH:P4L"),
            ("DH: V-P4L", "noise-DH:V-P4L-DH 3D"),
            ("DH: P4L", "noise-DH:P4L"),
        ),
        ("noise-SH", "noise-DH"),
    ),
}

_SERIES = {
    "tilt": (lambda x: dict(width=BASE_WIDTH, tilt=x, sigma_px=SIGMA_PX), TILTS, False),
    "occluded": (lambda x: dict(width=BASE_WIDTH, tilt=x, sigma_px=SIGMA_PX, occluded=True), TILTS, False),
    "width-SH": (lambda x: dict(width=x, tilt=0.0, sigma_px=SIGMA_PX), WIDTHS, True),
    "width-DH": (lambda x: dict(width=x, tilt=DH_TILT, sigma_px=SIGMA_PX), WIDTHS, True),
    "noise-SH": (lambda x: dict(width=BASE_WIDTH, tilt=0.0, sigma_px=x), NOISES, True),
    "noise-DH": (lambda x: dict(width=BASE_WIDTH, tilt=DH_TILT, sigma_px=x), NOISES, True),
}


class _Progress:
    """A progress bar on stderr when it is a terminal; silent otherwise."""

    def __init__(self, total: int):
        self.total, self.done, self.live = total, 0, sys.stderr.isatty()

    def step(self, label: str):
        self.done += 1
        if self.live:
            filled = int(30 * self.done / self.total)
            sys.stderr.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} {label:24s}")
            if self.done == self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()


def simulate_series(
    names, runs: int, seed: int, progress: _Progress | None = None, scene_options=None
) -> dict[str, list[Point]]:
    """Every curve of the named series at each of its x values: {"series:curve": [Point per x]}."""
    out: dict[str, list[Point]] = {}
    for name in names:
        make, xs, baselines = _SERIES[name]
        for i, x in enumerate(xs):
            point_seed = seed + 100_000 * (list(_SERIES).index(name) + 1) + 1000 * i
            point = simulate_point(
                runs=runs, seed=point_seed, baselines=baselines, scene_options=scene_options, **make(x)
            )
            for curve, curve_point in point.items():
                out.setdefault(f"{name}:{curve}", []).append(curve_point)
            if progress:
                progress.step(f"{name} {x:g}")
    return out


def _values(points: list[Point], metric: str, axis: int | None):
    if metric == "position":
        return [p.position_cm for p in points]
    assert axis is not None  # an orientation figure has a panel per axis
    return [p.orientation_deg[axis] for p in points]


def write_figure(figure: Figure, data: dict[str, list[Point]], out: Path):
    """fig.csv (every point), fig.md (the table) and fig.png (the plot, laid out as the paper's)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = figure.xs * (100 if figure.name in ("fig5", "fig6") else 1)
    axes_names = ("X^c (phi)", "Y^c (theta)", "Z^c (psi)")
    with open(out / f"{figure.name}.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "x",
                "curve",
                "mean_position_error_cm",
                "mean_orientation_error_phi_deg",
                "mean_orientation_error_theta_deg",
                "mean_orientation_error_psi_deg",
                "failures",
                "runs",
            ]
        )
        for label, key in figure.curves:
            for x, p in zip(xs, data[key]):
                writer.writerow(
                    [
                        f"{x:g}",
                        label,
                        f"{p.position_cm:.4f}",
                        *(f"{v:.4f}" for v in p.orientation_deg),
                        p.failures,
                        p.runs,
                    ]
                )
    lines = [f"# {figure.title}", ""]
    panels = [None] if figure.metric == "position" else [0, 1, 2]
    for axis in panels:
        unit = "mean E_P (cm)" if axis is None else f"mean E_O about {axes_names[axis]} (deg)"
        lines += [
            f"{unit}:",
            "",
            "| " + figure.x_label + " | " + " | ".join(label for label, _ in figure.curves) + " |",
            "|" + "---|" * (len(figure.curves) + 1),
        ]
        for i, x in enumerate(xs):
            row = [f"{_values(data[key], figure.metric, axis)[i]:.2f}" for _, key in figure.curves]
            lines.append(f"| {x:g} | " + " | ".join(row) + " |")
        lines.append("")
    runs = data[figure.curves[0][1]][0].runs
    lines.append(f"{runs} runs per point; failures (no finite pose) are left out of the means and counted in the CSV.")
    (out / f"{figure.name}.md").write_text("\n".join(lines) + "\n")

    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.0), squeeze=False)
    for ax, axis in zip(axes[0], panels):
        for label, key in figure.curves:
            ax.plot(xs, _values(data[key], figure.metric, axis), marker="o", markersize=3, label=label)
        ax.set_xlabel(figure.x_label)
        ax.set_ylabel("average E_P (cm)" if axis is None else f"average E_O, {axes_names[axis]} (deg)")
        ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(figure.title)
    fig.tight_layout()
    fig.savefig(out / f"{figure.name}.png", dpi=110)
    plt.close(fig)


def reproduce(names, runs: int = 1000, seed: int = 0, out: str | Path = "results", scene_options=None) -> list[Path]:
    """Write the named figures (or "all") to `out`; returns the files written. scene_options:
    the receiver rule's keywords for the Table II figures (see `simulate_point`)."""
    names = list(ALL) if "all" in names else list(dict.fromkeys(names))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    series = sorted({s for n in names if n in FIGURES for s in FIGURES[n].cases}, key=list(_SERIES).index)
    progress = _Progress(sum(len(_SERIES[s][1]) for s in series) + ("fig10" in names))
    data = simulate_series(series, runs, seed, progress, scene_options)
    written = []
    for name in names:
        if name == "fig10":
            write_experiment(experiment(max(1, runs // 9), seed), out)
            progress.step("fig10")
        else:
            write_figure(FIGURES[name], data, out)
        written += [out / f"{name}.{ext}" for ext in ("png", "csv", "md")]
    return written
