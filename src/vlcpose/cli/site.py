"""The command line's site captures: `vlcpose render --site SITE`, the site side of the `render`
command (`vlcpose locate` reads such a capture as any other)."""

from __future__ import annotations

import json
import math

import numpy as np

from ..errors import ArgumentError
from .progress import Progress

# The default site capture's rates: full frames as the paper's camera gives them (165 fps), or
# its 1500 fps region of interest, at 2.5 camera frames per chip as `vlcpose render`'s.
ROI_RATE, FULL_RATE, SAMPLES_PER_CHIP = 1500.0, 165.0, 2.5
# The default camera: Table II's (640 x 480, f = 800 px); the default position: this far below
# the luminaires' mean, looking straight up, turned by ROLL so that no edge runs along a row.
DEPTH, ROLL = 2.5, 0.3
SITE_RENDER_KEY = "site_render"


def site_seconds(chip_rate: float, rate: float, clock_error: float) -> float:
    """The shortest capture in which every transmitter in view is decoded and then used, wherever
    its cycle starts: two frames at the slowest clock `locate_site` reckons with (the receiver's
    2.5 %, or `clock_error` if more: it counts a frame as received that much late) and a camera
    frame, to a tenth of a second."""
    from ..vlc import FRAME_CHIPS
    from ..vlc.receiver import MAX_CLOCK_ERROR

    slowest = chip_rate * (1 - max(clock_error, MAX_CLOCK_ERROR))
    return math.ceil(10 * (2 * FRAME_CHIPS / slowest + 1 / rate)) / 10


def render_site_command(args) -> int:
    """A synthetic capture of every luminaire of a site file, with the truth in a sidecar."""
    from ..io import load_camera, output_kind, save_capture, sidecar_path
    from ..model.pose import Pose
    from ..model.site import Site
    from ..sim import look_at, table2_camera
    from ..sim.site_render import render_site, transmitter_band

    kind = output_kind(args.out)
    site = Site.load(args.site)
    if not site.luminaires:
        raise ArgumentError("{site} holds no luminaire to render: {path!r}", path=args.site)
    camera = load_camera(args.camera) if args.camera else table2_camera()
    centres = np.array([lum.center for lum in site.luminaires.values()])
    position = np.array(args.position, float) if args.position is not None else centres.mean(axis=0) - (0.0, 0.0, DEPTH)
    pose = Pose(look_at(position[None], position[None] + (0.0, 0.0, 1.0), np.array([ROLL]))[0], position)
    rate = FULL_RATE if args.full_frames else ROI_RATE
    chip_rate = rate / SAMPLES_PER_CHIP
    least = site_seconds(chip_rate, rate, args.clock_error)
    seconds = least if args.seconds is None else args.seconds
    if seconds < least:
        raise ArgumentError(
            "a site capture of {given:g} s may end before a transmitter in view is decoded and its"
            " corners used (wherever its cycle starts, a whole VLC frame lies in two at the slowest"
            " clock): {seconds} must be at least {least:g}",
            given=seconds,
            least=least,
        )
    times = np.arange(int(round(seconds * rate))) / rate
    roi = None if args.full_frames else transmitter_band(camera, site, pose)
    with Progress("rendering", args.quiet) as progress:
        rendered = render_site(
            camera,
            site,
            pose,
            times,
            chip_rate,
            clock_error=args.clock_error,
            roi=roi,
            seed=args.seed,
            progress=progress,
        )
    capture = rendered.capture
    with Progress(f"writing {args.out}", args.quiet) as progress:
        save_capture(capture, args.out, progress, codec=args.codec)
    sidecar = sidecar_path(args.out)
    meta = json.loads(sidecar.read_text()) if kind != "npz" else {}
    meta[SITE_RENDER_KEY] = rendered.truth_dict()
    sidecar.write_text(json.dumps(meta))
    shape = capture.frames.shape
    print(
        f"wrote {shape[0]} frames of {shape[2]} x {shape[1]} px at {rate:g} fps ({seconds:g} s; chip rate"
        f" {chip_rate:g}/s, each transmitter within {100 * args.clock_error:g} % of it) of {len(site.luminaires)}"
        f" luminaire(s) from {args.site} to {args.out}, and beside it {sidecar} (transmitters' ids, rates and"
        f" phases)"
    )
    return 0
