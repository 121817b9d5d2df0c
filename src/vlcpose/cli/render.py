"""`vlcpose render`: a synthetic capture of the bundled scene (or, with --site, of a site's
luminaires; with --beacons, photos of its tone beacons)."""

from __future__ import annotations

from ..errors import ArgumentError
from ..io.captures import VIDEO_SUFFIXES
from ..io.video import CODECS
from .arguments import COUNT, NON_NEGATIVE, POSITIVE, jpeg_quality, number
from .format import size_on_disk
from .progress import Progress


def add_parser(commands) -> None:
    """The `render` command's arguments."""
    p = commands.add_parser(
        "render",
        help="render a synthetic capture (.npz, PNG folder or video)",
        description="Render the bundled scene (the paper's experiment) as a camera would capture"
        " it. Beside a folder or a video, OUT.json keeps the camera, the chip rate"
        " and the frame times, so that `vlcpose locate OUT` needs no other flag.",
    )
    p.add_argument(
        "--out",
        required=True,
        help="capture.npz, a folder name (PNGs) or a lossless video (.avi, .mov: MagicYUV; .mkv, .mp4: FFV1)",
    )
    p.add_argument(
        "--codec",
        choices=CODECS,
        default="auto",
        help="a video's lossless codec: magicyuv (a sixth of FFV1's CPU to write and to read, a file a tenth"
        " larger; .avi, .mov), ffv1 (any video suffix) or auto, the cheapest the suffix takes (default)",
    )
    p.add_argument("--mode", choices=("leds", "panel"), default="leds")
    p.add_argument(
        "--seconds",
        type=POSITIVE,
        help="length of the capture: at least two VLC frames, 1.38 s (12.5 s with --full-frames), so"
        " that it holds a whole one (default 1.4 s, 12.5 s with --full-frames)",
    )
    p.add_argument(
        "--full-frames",
        action="store_true",
        help="full frames at 165 fps (66 chips/s) instead of a 1920 x 60 ROI at 1500 fps (600 chips/s)",
    )
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--site",
        help="site file (YAML/JSON, vlcpose.Site): render every luminaire of it as a panel,"
        " each transmitter with its own id, phase and clock error (default: the bundled"
        " scene); OUT.json beside OUT then holds the transmitters' truth",
    )
    p.add_argument(
        "--camera",
        help="with --site: camera file (default: Table II's, 640 x 480); with --beacons: the"
        " sensor's camera file, with row_time (default the Lumia 1020's, 7712 x 4352)",
    )
    p.add_argument(
        "--position",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="with --site: the camera's position, metres, looking straight up (default: 2.5 m below"
        " the luminaires' mean)",
    )
    p.add_argument(
        "--clock-error",
        type=NON_NEGATIVE,
        default=0.02,
        help="with --site: each transmitter's clock is off by up to this fraction (default 0.02)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument(
        "--beacons",
        metavar="SITE",
        help="render rolling-shutter photos of this site file's tone beacons instead (--out photo.jpg,"
        " or a folder for --photos N), with OUT.camera.json and OUT.truth.json beside them",
    )
    photo = p.add_argument_group("with --beacons")
    photo.add_argument("--photos", type=COUNT, default=1, help="how many (default 1)")
    photo.add_argument(
        "--distance",
        type=POSITIVE,
        nargs=2,
        default=(1.5, 3.5),
        metavar=("LOW", "HIGH"),
        help="the camera's distance below the beacons, m (default 1.5 3.5)",
    )
    photo.add_argument(
        "--tilt",
        type=NON_NEGATIVE,
        default=20.0,
        help="the beacons seen within this many degrees of straight up (default 20)",
    )
    photo.add_argument(
        "--margin",
        type=NON_NEGATIVE,
        default=80.0,
        help="every beacon at least this far inside the image, px (default 80)",
    )
    photo.add_argument("--exposure", type=POSITIVE, default=1 / 16_000, help="s (default 1/16000)")
    photo.add_argument("--jpeg-quality", type=jpeg_quality, default=90, help="1-100, 0 for PNG (default 90)")
    photo.add_argument("--portrait", action="store_true", help="the photo turned to portrait (bands along columns)")
    photo.add_argument("--colour", action="store_true", help="a colour photo (default grey)")
    photo.add_argument(
        "--lamps",
        type=number(int, strict=False),
        default=0,
        help="steady lamps on the ceiling near the beacons (default 0)",
    )
    photo.add_argument("--hot-pixels", type=number(int, strict=False), default=20, help="(default 20)")
    p.set_defaults(run=run)


def run(args) -> int:
    """A synthetic capture of a bundled scene, to .npz, a PNG folder or a video, with a sidecar
    beside a folder or a video so that `locate` needs no other flag."""
    if args.site and args.beacons:
        raise ArgumentError(
            "{site} renders a capture of a site's luminaires, {beacons} photos of its tone beacons: give one of them"
        )
    if args.codec != "auto" and (args.beacons or not args.out.lower().endswith(VIDEO_SUFFIXES)):
        raise ArgumentError(
            "{codec} chooses a video's codec: {out} must be a video ({suffixes})", suffixes=", ".join(VIDEO_SUFFIXES)
        )
    if args.site:
        from .site import render_site_command

        return render_site_command(args)
    if args.beacons:
        from .photos import render_beacons

        return render_beacons(args)
    from ..io import output_kind, sidecar_path, write_rendering
    from ..paper.demo import default_rendering

    # A bad output path is refused before the rendering, not after it.
    kind = output_kind(args.out)
    rendering = default_rendering(seed=args.seed, seconds=args.seconds, mode=args.mode, roi=not args.full_frames)
    # Each frame is written as it is made: memory does not grow with the capture's length.
    with Progress(f"rendering to {args.out}", args.quiet) as progress:
        count = write_rendering(rendering, args.out, progress, codec=args.codec)
    rate = 1.0 / (rendering.times[1] - rendering.times[0])
    rows, cols = rendering.frame_shape
    beside = "" if kind == "npz" else f", and beside it {sidecar_path(args.out)} (camera, chip rate, frame times)"
    print(
        f"wrote {count} frames of {cols} x {rows} px at {rate:g} fps ({count / rate:.2f} s;"
        f" chip rate {rendering.chip_rate:g}/s) to {args.out} ({size_on_disk(args.out)}){beside}"
    )
    return 0
