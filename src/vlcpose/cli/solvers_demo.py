"""`vlcpose solvers-demo`: one Table II scene solved by every method."""

from __future__ import annotations

import numpy as np

from ..estimation.solving import solve
from ..model import rotation
from ..sim import observe, random_scenes, table2_luminaire
from ..solvers import SOLVERS
from .arguments import COUNT, NON_NEGATIVE, POSITIVE
from .format import format_pose


def add_parser(commands) -> None:
    """The `solvers-demo` command's arguments."""
    p = commands.add_parser("solvers-demo", help="simulate one scene and solve it with every method")
    p.add_argument("--tilt", type=float, default=20.0, help="luminaire tilt about Y, degrees (default 20)")
    p.add_argument("--width", type=POSITIVE, default=0.4, help="luminaire width, metres (default 0.4)")
    p.add_argument("--sigma", type=NON_NEGATIVE, default=2.0, help="pixel noise per image (default 2)")
    p.add_argument("--images", type=COUNT, default=20, help="images averaged (default 20)")
    p.add_argument("--seed", type=int, default=7)
    p.set_defaults(run=run)


def run(args) -> int:
    """One Table II scene with a tilted luminaire, solved by every method."""
    luminaire = table2_luminaire(width=args.width, tilt_deg=args.tilt)
    scenes = random_scenes(1, luminaire=luminaire, seed=args.seed)
    truth = scenes.poses[0]
    pixels = observe(scenes.pixels, args.sigma, args.images, seed=args.seed + 1)[0]
    print(
        f"Table II scene: luminaire {1.2:.2f} m x {args.width:.2f} m at the ceiling centre, tilted"
        f" {args.tilt:g} deg about Y; pixel noise {args.sigma:g} px averaged over {args.images} images"
        f" (seed {args.seed})"
    )
    print(f"image points p1..p4 (px): {np.array2string(pixels, precision=2, separator=', ').replace(chr(10), '')}")
    print(f"{'truth':26s} {format_pose(truth)}")
    sigma_px = max(args.sigma, 1e-3) / np.sqrt(args.images)
    runs = [(name, {"sigma_px": sigma_px} if name == "ml" else {}) for name in SOLVERS]
    runs.append(("vp4l-dh", {"camera_height": truth.position[2]}))
    for name, options in runs:
        label = name + (" (height known)" if "camera_height" in options else "")
        result = solve(pixels, scenes.camera, luminaire, method=name, **options)
        error_cm = 100 * np.linalg.norm(result.pose.position - truth.position)
        angle = np.degrees(rotation.angle_between(result.pose.rotation, truth.rotation))
        print(
            f"{label:26s} {format_pose(result.pose)}   error {error_cm:6.2f} cm {angle:5.2f} deg"
            f"   reproj {result.reprojection_rms:6.2f} px   status {result.status}"
        )
    return 0
