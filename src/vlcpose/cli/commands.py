"""The `vlcpose` command: its parser, one module per subcommand (each with `add_parser` and
`run`), and the errors of ours told as the command line spells their arguments."""

from __future__ import annotations

import argparse
import sys

from ..errors import ArgumentError, VlcposeError
from . import demo, firmware_config, locate, render, reproduce, serve, simulate, solvers_demo

# How the command line spells the arguments that library errors name (errors.ArgumentError).
FLAGS = {
    "camera": "--camera",
    "chip_rate": "--chip-rate",
    "fps": "--fps",
    "seconds": "--seconds",
    "out": "--out",
    "site": "--site",
    "method": "--method",
    "track": "--track",
    "plot": "--plot",
    "photos": "--photos",
    "jpeg_quality": "--jpeg-quality",
    "distance": "--distance",
    "tilt": "--tilt",
    "beacons": "--beacons",
    "codec": "--codec",
    "points_noise": "--points-noise",
}

# In the order `vlcpose --help` lists them.
COMMANDS = (demo, render, locate, solvers_demo, simulate, reproduce, firmware_config, serve)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vlcpose", description="Camera pose from one VLC luminaire (V-P4L).")
    commands = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(commands)
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if getattr(args, "smooth", False) and not args.track:
        parser.error("argument --smooth: only with --track")
    if getattr(args, "track", False) and args.method != "ml":
        parser.error(
            f"argument --track: needs the poses' covariances, which only --method ml gives (got {args.method})"
        )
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
