"""`vlcpose locate`: poses from a capture of one luminaire or of several (`vlcpose.locate`, one
path), or from photos of tone beacons (`photos.locate_photos`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..locating.views_pose import POINTS_NOISE
from ..solvers import SOLVERS
from . import live
from .arguments import NON_NEGATIVE, POSITIVE
from .format import format_pose, track_and_report
from .progress import Progress


def add_parser(commands) -> None:
    """The `locate` command's arguments."""
    p = commands.add_parser(
        "locate",
        help="poses from a capture: .npz, a folder of images or a video",
        description="Poses from a capture. An .npz from `vlcpose render` carries all it needs;"
        " so does a folder or a video with the INPUT.json that render writes beside"
        " it. Otherwise give --camera and --chip-rate (and --fps for a folder).",
    )
    p.add_argument("input")
    p.add_argument(
        "--camera",
        help="camera file: JSON/YAML with fx, fy, cx, cy, width, height, dist, row_time;"
        " OpenCV's calibration output; ROS camera_info; or a Kalibr camchain (its cam0)"
        " (default: the capture's)",
    )
    p.add_argument("--chip-rate", type=POSITIVE, help="VLC chips per second (default: the capture's)")
    p.add_argument(
        "--fps",
        type=POSITIVE,
        help="frame rate, overriding the capture's frame times (needed for a folder of images without INPUT.json)",
    )
    p.add_argument("--method", default="ml", choices=sorted(SOLVERS))
    p.add_argument("--sigma-px", type=POSITIVE, default=0.1, help="corner noise for ml, pixels (default 0.1)")
    p.add_argument(
        "--points-noise",
        choices=POINTS_NOISE,
        default="residuals",
        help="the noise the covariance of a frame with several luminaires in view is stated at: the noise"
        " their fit's residuals show (default; exact map positions) or --sigma-px",
    )
    p.add_argument(
        "--out",
        type=live.poses_output,
        help="poses.csv, poses.json, poses.jsonl or - (JSON lines on stdout): columns named with their units"
        " (x_m, phi_deg, ...), each pose written as it is solved",
    )
    p.add_argument(
        "--track",
        action="store_true",
        help="run the tracker (vlcpose.Tracker, docs/tracking.md) over the located frames, each"
        " detection taken in once (a region-of-interest capture's key frame; a window of 16 full"
        " frames; of a capture of several luminaires, each window with its set of luminaires),"
        " the frames between predicted; the output keeps the per-frame columns and adds"
        " the filtered ones, named with the prefix filtered_ (filtered_x_m, ...,"
        " filtered_covariance_rad_m) and filtered_status (ml only)",
    )
    p.add_argument(
        "--smooth",
        action="store_true",
        help="with --track: the RTS smoother's estimates (each from the whole capture) in the"
        " filtered_ columns instead of the filter's",
    )
    p.add_argument(
        "--site",
        help="site file (YAML/JSON, vlcpose.Site). With a photo (JPEG/PNG) INPUT, or a folder or"
        " video of them and a site of tone beacons only: the pose from the beacons (one"
        " per frame, --out poses.csv|poses.json; --camera must give its row_time). With a"
        " capture and a site of luminaires: the pose from every luminaire in view, each"
        " decoded id checked against the site (a capture that `render --site` wrote is"
        " read so without it)",
    )
    p.add_argument(
        "--position-sigma",
        type=NON_NEGATIVE,
        metavar="M",
        help="with --site: the map's error, m, of every beacon and luminaire vertex (default the site"
        " file's position_sigma, else 0: an exact map)",
    )
    p.add_argument(
        "--calibration-px",
        type=NON_NEGATIVE,
        help="with --site and photos: the camera's own pixel error, added in quadrature to each blob's"
        " (default the camera file's calibration_px, else 0)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="with --site and one photo: draw it with each blob, its measured and assigned tone and the"
        " beacons reprojected through the pose (PNG, PDF, SVG: Matplotlib's formats)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    live.add_arguments(p)
    p.set_defaults(run=run)


def run(args) -> int:
    """Poses from a capture file, of one luminaire or several (with --site checked against it),
    or with --site the pose from photos of tone beacons (`photos`)."""
    from ..io import IMAGE_SUFFIXES
    from .photos import locate_photos

    # With --site, a photo, or a folder or video of photos of a site of tone beacons only, is
    # located from the beacons; any other input is a capture of luminaires.
    if args.live:
        return live.run(args)
    if args.site and (Path(args.input).suffix.lower() in IMAGE_SUFFIXES or _beacons_only(args.site)):
        return locate_photos(args)
    if not args.track:
        # Frame by frame, each pose written as it is solved (cli/live.py).
        return live.run(args)
    from ..io import load_camera, require_to_locate, write_poses
    from ..locating.frames import collected
    from ..locating.stream import Stream
    from ..model.site import Site

    # What is wrong with the input or the camera file, or missing, is told before the frames
    # are read (a minute for a long video), not after.
    require_to_locate(args.input, args.camera, args.chip_rate, args.fps)
    camera = load_camera(args.camera) if args.camera else None
    site = Site.load(args.site) if args.site else None
    if site is not None and args.position_sigma is not None:
        site = site.with_position_sigma(args.position_sigma)
    # The frames stream through as `locate` reads them (own-window geometry) and only their poses
    # are kept for the tracker (the smoother needs them all): memory does not grow with the
    # capture's images. A frame with several luminaires in view is solved by ml at sigma_px.
    run = Stream(
        args.input,
        camera,
        site,
        chip_rate=args.chip_rate,
        method=args.method,
        fps=args.fps,
        sigma_px=args.sigma_px,
        points_noise=args.points_noise,
    )
    count = run.source.info.count or 0
    with run, Progress(f"locating {args.input}", args.quiet) as progress:
        results = []
        for streamed in run:
            results.append(streamed.frame)
            if count and (run.frames % run.locator.window == 0 or run.frames == count):
                progress(run.frames, count)
    located = collected(run.locator, results, run.source.info.key_frame is not None)
    _report(located, results[0].time)
    tracked = track_and_report(located, args.smooth, "detection")
    if args.out:
        write_poses(located, args.out, tracked)
        print(f"wrote {args.out}")
    return 0


def _report(located, start: float) -> None:
    """Each luminaire tracked (id, status, when decoded), the poses, the last one."""
    for track in located.tracks:
        name = "?" if track.luminaire_id is None else track.luminaire_id
        verb = "named" if track.packets == [] and np.isfinite(track.decoded_at) else "decoded"
        when = "never decoded" if not np.isfinite(track.decoded_at) else f"{verb} at {track.decoded_at - start:.2f} s"
        print(
            f"luminaire {name}: {track.status}, {when}, {len(track.packets)} VLC frame(s), seen in"
            f" {len(track.seen)} window(s)"
        )
    if located.luminaire is not None:
        print(
            f"luminaire {located.luminaire_id} decoded from {len(located.packets)} VLC frame(s):"
            f" {np.round(located.luminaire.vertices_world, 3).tolist()} m"
        )
    ok = located.ok
    print(f"{located.frame_indices.size} poses from {located.times[0] - start:.2f} s, {int(ok.sum())} ok", end="")
    if ok.any():
        first = int(np.flatnonzero(ok)[0])
        print(f"; first fix at {located.times[first] - start:.2f} s from luminaire(s) {list(located.used[first])}")
    else:
        print()
    sets, counts = np.unique([",".join(map(str, u)) or "none" for u in located.used], return_counts=True)
    print("luminaires used per frame: " + "; ".join(f"{{{s}}} in {n}" for s, n in zip(sets, counts)))
    print(
        f"last: {format_pose(located.result.pose[-1])} status {located.status[-1]} from"
        f" luminaire(s) {list(located.used[-1])}"
    )


def _beacons_only(site_path) -> bool:
    """Whether the site file holds tone beacons and no luminaires."""
    from ..model.site import Site

    site = Site.load(site_path)
    return len(site.beacon_frequencies) > 0 and not site.luminaires
