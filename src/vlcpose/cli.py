"""The `vlcpose` command: `demo` and `simulate`."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from . import rotation
from .errors import VlcposeError
from .sim import observe, orientation_errors, random_scenes, table2_luminaire
from .solvers import SOLVERS
from .solving import solve


def _format_pose(pose) -> str:
    phi, theta, psi = np.degrees(pose.euler())
    x, y, z = pose.position
    return f"position ({x:8.4f}, {y:8.4f}, {z:8.4f}) m   euler phi/theta/psi ({phi:8.3f}, {theta:8.3f}, {psi:8.3f}) deg"


def demo(args) -> int:
    """The bundled default capture, the paper's experiment: rendered, located, compared with the truth."""
    from .demo import run_demo

    return run_demo(seed=args.seed, out=args.out)


def solvers_demo(args) -> int:
    """One Table II scene with a tilted luminaire, solved by every method."""
    luminaire = table2_luminaire(width=args.width, tilt_deg=args.tilt)
    scenes = random_scenes(1, luminaire=luminaire, seed=args.seed)
    truth = scenes.poses[0]
    pixels = observe(scenes.pixels, args.sigma, args.images, seed=args.seed + 1)[0]
    print(f"Table II scene: luminaire {1.2:.2f} m x {args.width:.2f} m at the ceiling centre, tilted"
          f" {args.tilt:g} deg about Y; pixel noise {args.sigma:g} px averaged over {args.images} images (seed {args.seed})")
    print(f"image points p1..p4 (px): {np.array2string(pixels, precision=2, separator=', ').replace(chr(10), '')}")
    print(f"{'truth':26s} {_format_pose(truth)}")
    sigma_px = max(args.sigma, 1e-3) / np.sqrt(args.images)
    runs = [(name, {"sigma_px": sigma_px} if name == "ml" else {}) for name in SOLVERS]
    runs.append(("vp4l-dh", {"camera_height": truth.position[2]}))
    for name, options in runs:
        label = name + (" (height known)" if "camera_height" in options else "")
        result = solve(pixels, scenes.camera, luminaire, method=name, **options)
        error_cm = 100 * np.linalg.norm(result.pose.position - truth.position)
        angle = np.degrees(rotation.angle_between(result.pose.rotation, truth.rotation))
        print(f"{label:26s} {_format_pose(result.pose)}   error {error_cm:6.2f} cm {angle:5.2f} deg"
              f"   reproj {result.reprojection_rms:6.2f} px   status {result.status}")
    return 0


def render_command(args) -> int:
    """A synthetic capture of a bundled scene, to .npz, a PNG folder or a video."""
    from .demo import default_capture
    from .io import save_capture

    capture = default_capture(seed=args.seed, seconds=args.seconds, mode=args.mode, roi=not args.full_frames)
    save_capture(capture, args.out)
    print(f"wrote {capture.frames.shape[0]} frames of {capture.frames.shape[2]} x {capture.frames.shape[1]} px to"
          f" {args.out} (chip rate {capture.chip_rate:g}/s)")
    return 0


def locate_command(args) -> int:
    """Poses from a capture file."""
    from .io import load_camera, load_capture, write_poses
    from .pipeline import locate

    capture = load_capture(args.input, fps=args.fps)
    camera = load_camera(args.camera) if args.camera else None
    total = capture.frames.shape[0]

    def progress(done, total):
        if total >= 2000:
            print(f"\rgeometry: {done}/{total} frames", end="", file=sys.stderr, flush=True)

    options = {"sigma_px": args.sigma_px} if args.method == "ml" else {}
    located = locate(capture, camera, method=args.method, chip_rate=args.chip_rate, progress=progress, **options)
    if total >= 2000:
        print(file=sys.stderr)
    ok = located.result.ok
    print(f"luminaire {located.luminaire_id} decoded from {len(located.packets)} VLC frame(s):"
          f" {np.round(located.luminaire.vertices_world, 3).tolist()} m")
    print(f"{located.frame_indices.size} poses, {int(ok.sum())} ok; last: {_format_pose(located.result.pose[-1])}"
          f" status {located.result.status[-1]}")
    if args.out:
        write_poses(located, args.out)
        print(f"wrote {args.out}")
    return 0


def simulate(args) -> int:
    """Seeded Monte Carlo on Table II scenes: mean errors as the paper's Figs. 3-8 report them."""
    luminaire = table2_luminaire(width=args.width, tilt_deg=args.tilt, tilt_axis=tuple(args.tilt_axis))
    scenes = random_scenes(args.runs, luminaire=luminaire, seed=args.seed, height_range=tuple(args.height_range))
    pixels = observe(scenes.pixels, args.sigma, args.images, seed=args.seed + 1)
    print(f"{args.runs} runs, seed {args.seed}: width {args.width:g} m, tilt {args.tilt:g} deg about"
          f" {tuple(args.tilt_axis)}, noise {args.sigma:g} px over {args.images} images, camera height"
          f" {args.height_range[0]:g}-{args.height_range[1]:g} m")
    print(f"{'method':24s} {'E_P mean':>9s} {'median':>8s} {'p95':>8s}  {'E_O mean phi/theta/psi (deg)':>29s}  {'ok':>6s}")
    for name in args.method:
        options = {"camera_height": scenes.poses.position[:, 2]} if args.known_height else {}
        if name == "ml":
            options["sigma_px"] = max(args.sigma, 1e-3) / np.sqrt(args.images)
        result = solve(pixels, scenes.camera, luminaire, method=name, **options)
        error = 100 * np.linalg.norm(result.pose.position - scenes.poses.position, axis=1)
        euler = np.degrees(orientation_errors(result.pose, scenes.poses))
        mean_euler = "/".join(f"{v:.2f}" for v in np.nanmean(euler, axis=0))
        print(f"{name:24s} {np.nanmean(error):8.2f}c {np.nanmedian(error):7.2f}c {np.nanpercentile(error, 95):7.2f}c"
              f"  {mean_euler:>29s}  {np.mean(result.ok):6.1%}")
    print("E_P in cm over all runs (a degenerate run, NaN, is left out); ok = share of poses with status ok")
    return 0


def reproduce_command(args) -> int:
    """The paper's figures as PNG, CSV and Markdown."""
    from .reproduce import reproduce

    scene_options = {"height_range": tuple(args.height_range), "aim_offset_deg": args.aim_offset}
    for path in reproduce(args.figures, runs=args.runs, seed=args.seed, out=args.out, scene_options=scene_options):
        print(path)
    return 0


def firmware_config_command(args) -> int:
    """The lines to paste into the transmitter sketch for one luminaire of a site file."""
    from .firmware import site_luminaire, sketch_config

    print(sketch_config(site_luminaire(args.site, args.id), args.id))
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vlcpose", description="Camera pose from one VLC luminaire (V-P4L).")
    commands = parser.add_subparsers(dest="command", required=True)

    p = commands.add_parser("demo", help="render the paper's experiment, locate the camera, compare with the truth")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default="results/demo_scene.png", help="picture of the scene (default results/demo_scene.png)")
    p.set_defaults(run=demo)

    p = commands.add_parser("render", help="render a synthetic capture (.npz, PNG folder or video)")
    p.add_argument("--out", required=True, help="capture.npz, a folder name, or video.avi")
    p.add_argument("--mode", choices=("leds", "panel"), default="leds")
    p.add_argument("--seconds", type=float, default=1.6)
    p.add_argument("--full-frames", action="store_true", help="full frames at 165 fps instead of a 1920 x 60 ROI at 1500 fps")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(run=render_command)

    p = commands.add_parser("locate", help="poses from a capture: .npz, a folder of images or a video")
    p.add_argument("input")
    p.add_argument("--camera", help="camera file: JSON/YAML with fx, fy, cx, cy, width, height, dist, or OpenCV's calibration output")
    p.add_argument("--chip-rate", type=float, help="VLC chips per second (default: the capture's)")
    p.add_argument("--fps", type=float, help="frame rate of a folder of images (or to override a video's)")
    p.add_argument("--method", default="ml", choices=sorted(SOLVERS))
    p.add_argument("--sigma-px", type=float, default=0.1, help="corner noise for ml, pixels (default 0.1)")
    p.add_argument("--out", help="poses.csv or poses.json")
    p.set_defaults(run=locate_command)

    p = commands.add_parser("solvers-demo", help="simulate one scene and solve it with every method")
    p.add_argument("--tilt", type=float, default=20.0, help="luminaire tilt about Y, degrees (default 20)")
    p.add_argument("--width", type=float, default=0.4, help="luminaire width, metres (default 0.4)")
    p.add_argument("--sigma", type=float, default=2.0, help="pixel noise per image (default 2)")
    p.add_argument("--images", type=int, default=20, help="images averaged (default 20)")
    p.add_argument("--seed", type=int, default=7)
    p.set_defaults(run=solvers_demo)

    p = commands.add_parser("simulate", help="Monte Carlo accuracy on the paper's Table II scenes")
    p.add_argument("--method", nargs="+", default=["ml", "vp4l"], choices=sorted(SOLVERS))
    p.add_argument("--runs", type=int, default=1000)
    p.add_argument("--tilt", type=float, default=0.0, help="degrees")
    p.add_argument("--tilt-axis", type=float, nargs=3, default=(0.0, 1.0, 0.0))
    p.add_argument("--width", type=float, default=0.4, help="metres")
    p.add_argument("--sigma", type=float, default=2.0, help="pixels, per image")
    p.add_argument("--images", type=int, default=20)
    p.add_argument("--height-range", type=float, nargs=2, default=(0.0, 2.0), help="camera heights, metres")
    p.add_argument("--known-height", action="store_true", help="give the solvers the true camera height (2D)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=simulate)

    from .reproduce import ALL

    p = commands.add_parser("reproduce", help="regenerate the paper's Figs. 3-8 and 10 (plot, CSV, table)")
    p.add_argument("figures", nargs="+", choices=list(ALL) + ["all"])
    p.add_argument("--runs", type=int, default=1000, help="Monte Carlo runs per point (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument("--height-range", type=float, nargs=2, default=(0.0, 2.0),
                   help="receiver heights, metres (default 0 2; the paper does not state them)")
    p.add_argument("--aim-offset", type=float, default=10.0,
                   help="largest angle between the optical axis and the luminaire, degrees (default 10)")
    p.set_defaults(run=reproduce_command)

    p = commands.add_parser("firmware-config", help="the transmitter sketch's lines for one luminaire of a site file")
    p.add_argument("--site", required=True,
                   help='site file, JSON: {"luminaires": [{"id": N, "vertices": [[x, y, z] x 4]}]}, metres, P1..P4')
    p.add_argument("--id", type=int, required=True, help="the luminaire's id in the site file")
    p.set_defaults(run=firmware_config_command)
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.run(args)
    except VlcposeError as exc:
        print(f"vlcpose: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
