"""`vlcpose simulate`: seeded Monte Carlo on the paper's Table II scenes."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..estimation.solving import solve
from ..sim import observe, orientation_errors, random_scenes, table2_luminaire
from ..solvers import SOLVERS
from .arguments import COUNT, NON_NEGATIVE, POSITIVE


def add_parser(commands) -> None:
    """The `simulate` command's arguments."""
    p = commands.add_parser("simulate", help="Monte Carlo accuracy on the paper's Table II scenes")
    p.add_argument("--method", nargs="+", default=["ml", "vp4l"], choices=sorted(SOLVERS))
    p.add_argument("--runs", type=COUNT, default=1000)
    p.add_argument("--tilt", type=float, default=0.0, help="degrees")
    p.add_argument("--tilt-axis", type=float, nargs=3, default=(0.0, 1.0, 0.0))
    p.add_argument("--width", type=POSITIVE, default=0.4, help="metres")
    p.add_argument("--sigma", type=NON_NEGATIVE, default=2.0, help="pixels, per image")
    p.add_argument("--images", type=COUNT, default=20)
    p.add_argument("--height-range", type=NON_NEGATIVE, nargs=2, default=(0.0, 2.0), help="camera heights, metres")
    p.add_argument("--known-height", action="store_true", help="give the solvers the true camera height (2D)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=run)


def run(args) -> int:
    """Seeded Monte Carlo on Table II scenes: mean errors as the paper's Figs. 3-8 report them."""
    luminaire = table2_luminaire(width=args.width, tilt_deg=args.tilt, tilt_axis=tuple(args.tilt_axis))
    scenes = random_scenes(args.runs, luminaire=luminaire, seed=args.seed, height_range=tuple(args.height_range))
    pixels = observe(scenes.pixels, args.sigma, args.images, seed=args.seed + 1)
    print(
        f"{args.runs} runs, seed {args.seed}: width {args.width:g} m, tilt {args.tilt:g} deg about"
        f" {tuple(args.tilt_axis)}, noise {args.sigma:g} px over {args.images} images, camera height"
        f" {args.height_range[0]:g}-{args.height_range[1]:g} m"
    )
    print(
        f"{'method':24s} {'E_P mean':>9s} {'median':>8s} {'p95':>8s}  {'E_O mean phi/theta/psi (deg)':>29s}  {'ok':>6s}"
    )
    for name in args.method:
        # solve's keywords, each of its own type.
        options: dict[str, Any] = {"camera_height": scenes.poses.position[:, 2]} if args.known_height else {}
        if name == "ml":
            options["sigma_px"] = max(args.sigma, 1e-3) / np.sqrt(args.images)
        result = solve(pixels, scenes.camera, luminaire, method=name, **options)
        error = 100 * np.linalg.norm(result.pose.position - scenes.poses.position, axis=1)
        euler = np.degrees(orientation_errors(result.pose, scenes.poses))
        mean_euler = "/".join(f"{v:.2f}" for v in np.nanmean(euler, axis=0))
        print(
            f"{name:24s} {np.nanmean(error):8.2f}c {np.nanmedian(error):7.2f}c {np.nanpercentile(error, 95):7.2f}c"
            f"  {mean_euler:>29s}  {np.mean(result.ok):6.1%}"
        )
    print("E_P in cm over all runs (a degenerate run, NaN, is left out); ok = share of poses with status ok")
    return 0
