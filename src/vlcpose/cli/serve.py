"""`vlcpose serve`: the command line of the service (vlcpose.service: its parser and its run). Imports nothing
of the service's stack until it runs, so that `vlcpose --help` and the other commands stay light
and work without the `serve` extra."""

from __future__ import annotations

import math
import os
import socket
import sys

from ..errors import ArgumentError
from ..service.settings import (
    DEFAULT_HOST,
    DEFAULT_MAX_BODY_MB,
    DEFAULT_PORT,
    DEFAULT_QUEUE,
    DEFAULT_TIMEOUT_S,
    Settings,
)
from .arguments import number

# Seconds the service waits, once told to stop, for open requests and feeds before it cancels them.
GRACEFUL_SHUTDOWN_S = 3


def add_parser(commands) -> None:
    """`serve`'s subcommand parser, added to the `vlcpose` command's subparsers."""
    p = commands.add_parser(
        "serve",
        help="an HTTP service: poses from photos and known points, a live map of the devices",
        description="Serve the pose of a photo of a site's tone beacons (POST /v1/locate) and from known points"
        " (POST /v1/solve), the site (GET /v1/site), each device's last pose (GET /v1/devices), a live"
        " feed of every new pose (GET /v1/feed, server-sent events) and /healthz; the API's schema at"
        " /openapi.json; the live map at /. Solves run in a pool of solver processes behind a bounded"
        " queue: a full queue answers 503 with Retry-After.",
    )
    p.add_argument("--site", required=True, help="site file (YAML/JSON, vlcpose.Site): the beacons photos are of")
    p.add_argument(
        "--camera",
        required=True,
        help="camera file of the photos (any format `vlcpose locate --camera` reads, with row_time); a"
        " request may send its device's own",
    )
    p.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"address to listen on (default {DEFAULT_HOST}: this machine only; 0.0.0.0 for every"
        " interface, behind --token)",
    )
    p.add_argument(
        "--port",
        type=number(int, 0, strict=False),
        default=DEFAULT_PORT,
        help=f"port (default {DEFAULT_PORT}; 0 for any free one, printed)",
    )
    p.add_argument(
        "--token",
        help="require the header Authorization: Bearer TOKEN on /v1/ (401 without it); also"
        " read from VLCPOSE_TOKEN, which other users' `ps` does not show",
    )
    p.add_argument(
        "--db",
        metavar="FILE",
        help="SQLite file that keeps the devices' poses across restarts and shares them (and the feed)"
        " between services that open it (default: in memory)",
    )
    p.add_argument(
        "--workers", type=number(int, 0, strict=True), default=0, help="solver processes (default: one per core)"
    )
    p.add_argument(
        "--queue",
        type=number(int, 0, strict=True),
        default=DEFAULT_QUEUE,
        help=f"requests that may wait for a solver process; more get 503 (default {DEFAULT_QUEUE})",
    )
    p.add_argument(
        "--timeout",
        type=number(float, 0, strict=True),
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help="seconds a request may take in a solver process, which is then replaced; the request"
        f" gets 504 (default {DEFAULT_TIMEOUT_S:g})",
    )
    p.add_argument(
        "--max-body-mb",
        type=number(float, 0, strict=True),
        default=DEFAULT_MAX_BODY_MB,
        metavar="MB",
        help=f"largest request body, MB; larger get 413 (default {DEFAULT_MAX_BODY_MB:g})",
    )
    p.add_argument(
        "--bounds",
        type=float,
        nargs=6,
        metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
        help="the room, world metres, drawn on the map (default: the site's extent and half a metre)",
    )
    p.add_argument(
        "--position-sigma",
        type=number(float, 0, strict=False),
        metavar="M",
        help="the map's error, m, of every beacon (default the site file's position_sigma)",
    )
    p.add_argument(
        "--calibration-px",
        type=number(float, 0, strict=False),
        metavar="P",
        help="the camera's own pixel error (default the camera file's calibration_px)",
    )
    p.add_argument("--quiet", action="store_true", help="no log line per request, only warnings and errors")
    p.set_defaults(run=run)


def settings_of(args) -> Settings:
    """The service's settings of the parsed flags."""
    bounds = None
    if args.bounds is not None:
        low, high = tuple(args.bounds[:3]), tuple(args.bounds[3:])
        if not all(math.isfinite(v) for v in args.bounds) or not all(a < b for a, b in zip(low, high)):
            raise ArgumentError(
                "--bounds: each minimum must be below its maximum, finite, got {given}",
                given=" ".join(f"{v:g}" for v in args.bounds),
            )
        bounds = (low, high)
    return Settings(
        site=args.site,
        camera=args.camera,
        token=args.token or os.environ.get("VLCPOSE_TOKEN") or None,
        db=args.db,
        workers=args.workers,
        queue=args.queue,
        timeout=args.timeout,
        max_body_mb=args.max_body_mb,
        bounds=bounds,
        position_sigma=args.position_sigma,
        calibration_px=args.calibration_px,
    )


def run(args) -> int:
    """Runs the service until it is stopped (Ctrl-C, SIGTERM)."""
    try:
        import fastapi  # noqa: F401
        import uvicorn
    except ImportError as exc:
        raise ArgumentError(
            "vlcpose serve needs the service's packages ({missing} is missing): pip install 'vlcpose[serve]'",
            missing=exc.name,
        ) from None
    from ..service.app import create_app

    settings = settings_of(args)
    where: dict[str, object] = {}

    def announce():
        print(
            f"vlcpose serve: http://{where['host']}:{where['port']}/ (the map; the API under /v1, its schema"
            f" /openapi.json); {settings.workers} solver process(es), queue {settings.queue},"
            f" {'token required' if settings.token else 'no token'}, devices in"
            f" {settings.db if settings.db else 'memory'}",
            flush=True,
        )

    # The site and camera files are read (and refused, naming them) before the port is taken.
    app = create_app(settings, announce=announce)
    listener = _listen(args.host, args.port)
    host, where["port"] = listener.getsockname()[:2]
    where["host"] = f"[{host}]" if ":" in host else host
    config = uvicorn.Config(
        app,
        log_level="warning" if args.quiet else "info",
        access_log=not args.quiet,
        timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
        lifespan="on",
    )
    server = uvicorn.Server(config)
    try:
        server.run(sockets=[listener])
    except KeyboardInterrupt:
        # uvicorn shuts down on Ctrl-C, then raises it again for its caller: here, the end.
        pass
    if not server.started:
        print("vlcpose: error: the service did not start (above: why)", file=sys.stderr)
        return 1
    return 0


def _listen(host: str, port: int) -> socket.socket:
    """A socket bound to host:port (port 0: a free one), or ArgumentError saying why not."""
    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
        listener = socket.socket(family, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((host, port))
    except OSError as exc:
        raise ArgumentError(
            "--host {host} --port {port}: cannot listen there: {why}", host=host, port=port, why=exc.strerror or exc
        ) from None
    return listener
