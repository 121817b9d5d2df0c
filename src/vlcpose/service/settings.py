"""What a service runs with: `vlcpose serve`'s flags, or the environment of `uvicorn --factory
vlcpose.service.app:from_environment` (one VLCPOSE_ variable a flag, below)."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

# The service's defaults, the flags' (vlcpose serve --help).
DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8000
DEFAULT_QUEUE = 16
DEFAULT_TIMEOUT_S = 60.0
DEFAULT_MAX_BODY_MB = 50.0


def default_workers() -> int:
    """One solver process per core this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@dataclass(frozen=True)
class Settings:
    """site, camera: the site file and the camera file (what a photo without its own camera file
    was taken with); token: the bearer token the API requires (None: none); db: the SQLite file
    that keeps the devices' poses (None: in memory); workers: solver processes; queue: requests
    that may wait for them; timeout: seconds a request may take in a solver process; max_body_mb:
    the largest request body, in MB (10^6 bytes); bounds: the room, ((xmin, ymin, zmin), (xmax,
    ymax, zmax)) world metres, drawn on the map (None: the site's extent); position_sigma,
    calibration_px: as `vlcpose locate`'s flags (None: the site file's, the camera file's)."""

    site: str
    camera: str
    token: str | None = None
    db: str | None = None
    workers: int = 0
    queue: int = DEFAULT_QUEUE
    timeout: float = DEFAULT_TIMEOUT_S
    max_body_mb: float = DEFAULT_MAX_BODY_MB
    bounds: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    position_sigma: float | None = None
    calibration_px: float | None = None

    def __post_init__(self):
        if self.workers <= 0:
            object.__setattr__(self, "workers", default_workers())

    @property
    def max_body(self) -> int:
        return int(self.max_body_mb * 1e6)


# Environment variable -> (setting, how its text reads: each setting's own type, hence Any).
ENVIRONMENT: dict[str, tuple[str, Callable[[str], Any]]] = {
    "VLCPOSE_SITE": ("site", str),
    "VLCPOSE_CAMERA": ("camera", str),
    "VLCPOSE_TOKEN": ("token", str),
    "VLCPOSE_DB": ("db", str),
    "VLCPOSE_WORKERS": ("workers", int),
    "VLCPOSE_QUEUE": ("queue", int),
    "VLCPOSE_TIMEOUT": ("timeout", float),
    "VLCPOSE_MAX_BODY_MB": ("max_body_mb", float),
    "VLCPOSE_BOUNDS": ("bounds", lambda text: _bounds([float(v) for v in text.split()])),
    "VLCPOSE_POSITION_SIGMA": ("position_sigma", float),
    "VLCPOSE_CALIBRATION_PX": ("calibration_px", float),
}


def _bounds(values: list[float]):
    if len(values) != 6:
        raise ValueError(f"6 numbers (xmin ymin zmin xmax ymax zmax), got {len(values)}")
    low, high = tuple(values[:3]), tuple(values[3:])
    if not all(a < b for a, b in zip(low, high)):
        raise ValueError(f"each minimum below its maximum, got {values}")
    return low, high


def settings_from_environment(environ=None) -> Settings:
    """The settings of the VLCPOSE_ variables; ValueError naming the variable that is missing
    or does not read."""
    environ = os.environ if environ is None else environ
    values = {}
    for name, (setting, read) in ENVIRONMENT.items():
        text = environ.get(name)
        if text is None or text == "":
            continue
        try:
            values[setting] = read(text)
        except ValueError as exc:
            raise ValueError(f"{name}={text!r}: {exc}") from None
    missing = [name for name in ("VLCPOSE_SITE", "VLCPOSE_CAMERA") if ENVIRONMENT[name][0] not in values]
    if missing:
        raise ValueError(f"set {' and '.join(missing)} (the site file and the camera file the service serves)")
    return Settings(**values)
