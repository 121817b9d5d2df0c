"""The `vlcpose` command: `demo` and `simulate`."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..model import rotation
from ..errors import ArgumentError, VlcposeError
from .progress import Progress
from ..sim import observe, orientation_errors, random_scenes, table2_luminaire
from ..solvers import SOLVERS
from ..estimation.solving import solve


def _format_pose(pose) -> str:
    phi, theta, psi = np.degrees(pose.euler())
    x, y, z = pose.position
    return f"position ({x:8.4f}, {y:8.4f}, {z:8.4f}) m   euler phi/theta/psi ({phi:8.3f}, {theta:8.3f}, {psi:8.3f}) deg"


def demo(args) -> int:
    """The bundled default capture, the paper's experiment: rendered, located, compared with the truth."""
    from ..paper.demo import run_demo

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
    """A synthetic capture of a bundled scene, to .npz, a PNG folder or a video, with a sidecar
    beside a folder or a video so that `locate` needs no other flag."""
    if args.site and args.beacons:
        raise ArgumentError("{site} renders a capture of a site's luminaires, {beacons} photos of its tone beacons:"
                            " give one of them")
    if args.site:
        from .site import render_site_command

        return render_site_command(args)
    if args.beacons:
        from .photos import render_beacons

        return render_beacons(args)
    from ..paper.demo import default_capture
    from ..io.captures import output_kind, save_capture, sidecar_path

    # A bad output path is refused before the rendering, not after it.
    kind = output_kind(args.out)
    with Progress("rendering", args.quiet) as progress:
        capture = default_capture(seed=args.seed, seconds=args.seconds, mode=args.mode, roi=not args.full_frames,
                                  progress=progress)
    with Progress(f"writing {args.out}", args.quiet) as progress:
        save_capture(capture, args.out, progress)
    rate = 1.0 / (capture.times[1] - capture.times[0])
    beside = "" if kind == "npz" else f", and beside it {sidecar_path(args.out)} (camera, chip rate, frame times)"
    print(f"wrote {capture.frames.shape[0]} frames of {capture.frames.shape[2]} x {capture.frames.shape[1]} px at"
          f" {rate:g} fps ({capture.frames.shape[0] / rate:.2f} s; chip rate {capture.chip_rate:g}/s) to {args.out}"
          f" ({_size(args.out)}){beside}")
    return 0


def _size(path) -> str:
    """The size on disk of a file or a folder's files, in MB."""
    path = Path(path)
    files = path.rglob("*") if path.is_dir() else [path]
    return f"{sum(f.stat().st_size for f in files if f.is_file()) / 1e6:.1f} MB"


def locate_command(args) -> int:
    """Poses from a capture file (of several luminaires: `ceiling_cli`), or with --site the pose
    from a photo of tone beacons."""
    from .site import is_site_capture, locate_site_command
    from ..io.captures import IMAGE_SUFFIXES

    # With --site, a photo, or a folder or video of photos of a site of tone beacons only, is
    # located from the beacons; any other input is a capture of the site's luminaires, as one
    # that `render --site` wrote is without --site.
    if args.site and (Path(args.input).suffix.lower() in IMAGE_SUFFIXES or _beacons_only(args.site)):
        return _locate_photo(args)
    if args.site or is_site_capture(args.input):
        return locate_site_command(args)
    from ..io.captures import load_camera, load_capture, require_to_locate, write_poses
    from ..locating.frames import locate

    # What is wrong with the input or the camera file, or missing, is told before the frames
    # are read (a minute for a long video), not after.
    require_to_locate(args.input, args.camera, args.chip_rate, args.fps)
    camera = load_camera(args.camera) if args.camera else None
    with Progress(f"reading {args.input}", args.quiet) as progress:
        capture = load_capture(args.input, fps=args.fps, progress=progress)
    options = {"sigma_px": args.sigma_px} if args.method == "ml" else {}
    with Progress("finding the luminaire", args.quiet) as progress:
        located = locate(capture, camera, method=args.method, chip_rate=args.chip_rate, progress=progress,
                         **options)
    ok = located.result.ok
    print(f"luminaire {located.luminaire_id} decoded from {len(located.packets)} VLC frame(s):"
          f" {np.round(located.luminaire.vertices_world, 3).tolist()} m")
    print(f"{located.frame_indices.size} poses, {int(ok.sum())} ok; last: {_format_pose(located.result.pose[-1])}"
          f" status {located.result.status[-1]}")
    tracked = None
    if args.track:
        from ..track import track

        # The poses of one detection (a key frame, a window of frames) are one measurement.
        measured = located.measured
        tracked = track(located.times, located.result, smooth=args.smooth, measured=measured)
        kinds, counts = np.unique(tracked.status, return_counts=True)
        print(f"{'smoothed' if args.smooth else 'filtered'} from {int(measured.sum())} detection(s):"
              f" last {_format_pose(tracked.poses[-1])};"
              f" frames {', '.join(f'{n} {kind}' for kind, n in zip(kinds, counts))}")
    if args.out:
        write_poses(located, args.out, tracked)
        print(f"wrote {args.out}")
    return 0


def _beacons_only(site_path) -> bool:
    """Whether the site file holds tone beacons and no luminaires."""
    from ..model.site import Site

    site = Site.load(site_path)
    return len(site.beacon_frequencies) > 0 and not site.luminaires


def _locate_photo(args) -> int:
    """Poses from rolling-shutter photos of a site's tone beacons (`vlcpose.locate_image`)."""
    from .photos import locate_photos

    return locate_photos(args, _format_pose)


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
    from ..paper.reproduce import reproduce

    scene_options = {"height_range": tuple(args.height_range), "aim_offset_deg": args.aim_offset}
    for path in reproduce(args.figures, runs=args.runs, seed=args.seed, out=args.out, scene_options=scene_options):
        print(path)
    return 0


def firmware_config_command(args) -> int:
    """The lines to paste into the transmitter sketch for one luminaire of a site file."""
    from ..vlc.firmware import site_luminaire, sketch_config

    print(sketch_config(site_luminaire(args.site, args.id), args.id))
    return 0


# How the command line spells the arguments that library errors name (errors.ArgumentError).
FLAGS = {"camera": "--camera", "chip_rate": "--chip-rate", "fps": "--fps", "seconds": "--seconds", "out": "--out",
         "site": "--site", "method": "--method", "track": "--track", "plot": "--plot", "photos": "--photos",
         "jpeg_quality": "--jpeg-quality", "distance": "--distance", "tilt": "--tilt", "beacons": "--beacons"}


def _number(kind, minimum: float = 0.0, strict: bool = True):
    """An argparse type: a finite number of `kind` above `minimum` (at least `minimum` when not
    strict); argparse's error then names the flag."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a{'n integer' if kind is int else ' number'},"
                                             f" got {text!r}") from None
        if not math.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"must be {'above' if strict else 'at least'} {minimum:g}, got {text!r}")
        return value

    return parse


POSITIVE, COUNT, NON_NEGATIVE = _number(float), _number(int), _number(float, strict=False)


def _quality(text: str) -> int:
    """An argparse type: a JPEG quality, 1-100, or 0 for none."""
    value = _number(int, strict=False)(text)
    if value > 100:
        raise argparse.ArgumentTypeError(f"must be 0 (PNG) or 1-100, got {text!r}")
    return value


def _poses_file(text: str) -> str:
    """An argparse type: a .csv or .json path, refused before the work rather than after it."""
    if Path(text).suffix.lower() not in (".csv", ".json"):
        raise argparse.ArgumentTypeError(f"expected poses.csv or poses.json, got {text!r}")
    return text


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vlcpose", description="Camera pose from one VLC luminaire (V-P4L).")
    commands = parser.add_subparsers(dest="command", required=True)

    p = commands.add_parser("demo", help="render the paper's experiment, locate the camera, compare with the truth")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default="results/demo_scene.png", help="picture of the scene (default results/demo_scene.png)")
    p.set_defaults(run=demo)

    p = commands.add_parser("render", help="render a synthetic capture (.npz, PNG folder or video)",
                            description="Render the bundled scene (the paper's experiment) as a camera would capture"
                                        " it. Beside a folder or a video, OUT.json keeps the camera, the chip rate"
                                        " and the frame times, so that `vlcpose locate OUT` needs no other flag.")
    p.add_argument("--out", required=True,
                   help="capture.npz, a folder name (PNGs) or a video (.avi, .mkv, .mp4, .mov: lossless FFV1)")
    p.add_argument("--mode", choices=("leds", "panel"), default="leds")
    p.add_argument("--seconds", type=POSITIVE,
                   help="length of the capture: at least two VLC frames, 1.38 s (12.5 s with --full-frames), so"
                        " that it holds a whole one (default 1.4 s, 12.5 s with --full-frames)")
    p.add_argument("--full-frames", action="store_true",
                   help="full frames at 165 fps (66 chips/s) instead of a 1920 x 60 ROI at 1500 fps (600 chips/s)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--site", help="site file (YAML/JSON, vlcpose.Site): render every luminaire of it as a panel,"
                                  " each transmitter with its own id, phase and clock error (default: the bundled"
                                  " scene); OUT.json beside OUT then holds the transmitters' truth")
    p.add_argument("--camera", help="with --site: camera file (default: Table II's, 640 x 480); with --beacons: the"
                                    " sensor's camera file, with row_time (default the Lumia 1020's, 7712 x 4352)")
    p.add_argument("--position", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="with --site: the camera's position, metres, looking straight up (default: 2.5 m below"
                        " the luminaires' mean)")
    p.add_argument("--clock-error", type=NON_NEGATIVE, default=0.02,
                   help="with --site: each transmitter's clock is off by up to this fraction (default 0.02)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--beacons", metavar="SITE",
                   help="render rolling-shutter photos of this site file's tone beacons instead (--out photo.jpg,"
                        " or a folder for --photos N), with OUT.camera.json and OUT.truth.json beside them")
    photo = p.add_argument_group("with --beacons")
    photo.add_argument("--photos", type=COUNT, default=1, help="how many (default 1)")
    photo.add_argument("--distance", type=POSITIVE, nargs=2, default=(1.5, 3.5), metavar=("LOW", "HIGH"),
                       help="the camera's distance below the beacons, m (default 1.5 3.5)")
    photo.add_argument("--tilt", type=NON_NEGATIVE, default=20.0,
                       help="the beacons seen within this many degrees of straight up (default 20)")
    photo.add_argument("--margin", type=NON_NEGATIVE, default=80.0,
                       help="every beacon at least this far inside the image, px (default 80)")
    photo.add_argument("--exposure", type=POSITIVE, default=1 / 16_000, help="s (default 1/16000)")
    photo.add_argument("--jpeg-quality", type=_quality, default=90, help="1-100, 0 for PNG (default 90)")
    photo.add_argument("--portrait", action="store_true", help="the photo turned to portrait (bands along columns)")
    photo.add_argument("--colour", action="store_true", help="a colour photo (default grey)")
    photo.add_argument("--lamps", type=_number(int, strict=False), default=0,
                       help="steady lamps on the ceiling near the beacons (default 0)")
    photo.add_argument("--hot-pixels", type=_number(int, strict=False), default=20, help="(default 20)")
    p.set_defaults(run=render_command)

    p = commands.add_parser("locate", help="poses from a capture: .npz, a folder of images or a video",
                            description="Poses from a capture. An .npz from `vlcpose render` carries all it needs;"
                                        " so does a folder or a video with the INPUT.json that render writes beside"
                                        " it. Otherwise give --camera and --chip-rate (and --fps for a folder).")
    p.add_argument("input")
    p.add_argument("--camera", help="camera file: JSON/YAML with fx, fy, cx, cy, width, height, dist, row_time;"
                                    " OpenCV's calibration output; ROS camera_info; or a Kalibr camchain (its cam0)"
                                    " (default: the capture's)")
    p.add_argument("--chip-rate", type=POSITIVE, help="VLC chips per second (default: the capture's)")
    p.add_argument("--fps", type=POSITIVE, help="frame rate, overriding the capture's frame times (needed for a"
                                                " folder of images without INPUT.json)")
    p.add_argument("--method", default="ml", choices=sorted(SOLVERS))
    p.add_argument("--sigma-px", type=POSITIVE, default=0.1, help="corner noise for ml, pixels (default 0.1)")
    p.add_argument("--out", type=_poses_file,
                   help="poses.csv or poses.json (columns named with their units: x_m, phi_deg, ...)")
    p.add_argument("--track", action="store_true",
                   help="run the tracker (vlcpose.Tracker, docs/tracking.md) over the located frames, each"
                        " detection taken in once (a region-of-interest capture's key frame; a window of 16 full"
                        " frames), the frames between predicted; the output keeps the per-frame columns and adds"
                        " the filtered ones, named with the prefix filtered_ (filtered_x_m, ...,"
                        " filtered_covariance_rad_m) and filtered_status (ml only)")
    p.add_argument("--smooth", action="store_true",
                   help="with --track: the RTS smoother's estimates (each from the whole capture) in the"
                        " filtered_ columns instead of the filter's")
    p.add_argument("--site", help="site file (YAML/JSON, vlcpose.Site). With a photo (JPEG/PNG) INPUT, or a folder or"
                                  " video of them and a site of tone beacons only: the pose from the beacons (one"
                                  " per frame, --out poses.csv|poses.json; --camera must give its row_time). With a"
                                  " capture and a site of luminaires: the pose from every luminaire in view, each"
                                  " decoded id checked against the site (a capture that `render --site` wrote is"
                                  " read so without it)")
    p.add_argument("--position-sigma", type=NON_NEGATIVE, metavar="M",
                   help="with --site: the map's error, m, of every beacon and luminaire vertex (default the site"
                        " file's position_sigma, else 0: an exact map)")
    p.add_argument("--calibration-px", type=NON_NEGATIVE,
                   help="with --site and photos: the camera's own pixel error, added in quadrature to each blob's"
                        " (default the camera file's calibration_px, else 0)")
    p.add_argument("--plot", metavar="FILE",
                   help="with --site and one photo: draw it with each blob, its measured and assigned tone and the"
                        " beacons reprojected through the pose (PNG, PDF, SVG: Matplotlib's formats)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=locate_command)

    p = commands.add_parser("solvers-demo", help="simulate one scene and solve it with every method")
    p.add_argument("--tilt", type=float, default=20.0, help="luminaire tilt about Y, degrees (default 20)")
    p.add_argument("--width", type=POSITIVE, default=0.4, help="luminaire width, metres (default 0.4)")
    p.add_argument("--sigma", type=NON_NEGATIVE, default=2.0, help="pixel noise per image (default 2)")
    p.add_argument("--images", type=COUNT, default=20, help="images averaged (default 20)")
    p.add_argument("--seed", type=int, default=7)
    p.set_defaults(run=solvers_demo)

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
    p.set_defaults(run=simulate)

    from ..paper.reproduce import ALL

    p = commands.add_parser("reproduce", help="regenerate the paper's Figs. 3-8 and 10 (plot, CSV, table)")
    p.add_argument("figures", nargs="+", choices=list(ALL) + ["all"])
    p.add_argument("--runs", type=COUNT, default=1000, help="Monte Carlo runs per point (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument("--height-range", type=NON_NEGATIVE, nargs=2, default=(0.0, 2.0),
                   help="receiver heights, metres (default 0 2; the paper does not state them)")
    p.add_argument("--aim-offset", type=float, default=10.0,
                   help="largest angle between the optical axis and the luminaire, degrees (default 10)")
    p.set_defaults(run=reproduce_command)

    p = commands.add_parser("firmware-config", help="the transmitter sketch's lines for one luminaire of a site file")
    p.add_argument("--site", required=True,
                   help='site file, YAML or JSON: {"luminaires": [{"id": N, "vertices": [[x, y, z] x 4]}]},'
                        ' metres, P1..P4 (vlcpose.Site)')
    p.add_argument("--id", type=int, required=True, help="the luminaire's id in the site file")
    p.set_defaults(run=firmware_config_command)
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if getattr(args, "smooth", False) and not args.track:
        parser.error("argument --smooth: only with --track")
    if getattr(args, "track", False) and args.method != "ml":
        parser.error(f"argument --track: needs the poses' covariances, which only --method ml gives"
                     f" (got {args.method})")
    if args.command == "render" and not args.site:
        if args.position is not None:
            parser.error("argument --position: only with --site")
        if args.camera is not None and not args.beacons:
            parser.error("argument --camera: only with --site or --beacons")
    low, high = getattr(args, "height_range", (0, 0))
    if low > high:
        parser.error(f"argument --height-range: the lowest height comes first, got {low:g} {high:g}")
    try:
        return args.run(args)
    except VlcposeError as exc:
        message = exc.naming(FLAGS) if isinstance(exc, ArgumentError) else str(exc)
        print(f"vlcpose: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
