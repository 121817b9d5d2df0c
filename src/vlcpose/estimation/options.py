"""`SolveOptions`: `solve`'s and `solve_points`' options as one frozen value, and which of them each
method takes (`METHOD_OPTIONS`), the table `solve` checks a call's options against."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..errors import OptionError
from ..solvers import DEFAULT_REFINE, DEFAULT_SIGMA_PX, DEFAULT_STEPS, RefineOptions

DEFAULT_MAX_REPROJECTION = 0.1

# The options each of `vlcpose.SOLVERS` takes, besides max_reprojection and check_mirror, which
# every method takes (tests/estimation/test_options.py checks them against the solvers' keywords).
METHOD_OPTIONS: dict[str, tuple[str, ...]] = {
    "ml": ("sigma_px", "camera_height", "gravity", "gravity_sigma", "bounds", "refine"),
    "absolute": (),
    "vp4l": ("camera_height", "room_height", "steps"),
    "vp4l-basic": ("camera_height",),
    "vp4l-dh": ("camera_height", "room_height", "steps"),
}
# The options of `solve_points`, which solves by maximum likelihood alone.
POINTS_OPTIONS = ("sigma_px", "max_reprojection", "gravity", "gravity_sigma", "bounds", "refine")


@dataclass(frozen=True, eq=False)
class SolveOptions:
    """The options of `vlcpose.solve` and `vlcpose.solve_points`, one frozen value to keep and pass
    around; each field is the keyword of the same name (its meaning: `solve`'s docstring), and its
    default is that keyword's. A field left at its default is not given: only the fields given
    must be ones the method takes (`METHOD_OPTIONS`).

    Parameters
    ----------
    sigma_px : float
        Pixels, the noise's standard deviation ("ml"; `solve_points` also takes (K,) or (K, 2)).
    max_reprojection : float
        Fraction of the luminaire's longer image diagonal past which a pose is "inconsistent".
    check_mirror : bool or None
        Whether doubtful scenes are re-solved in the reversed vertex order; None: the method's default.
    camera_height : float or (N,) array or None
        Metres, the camera's known height.
    room_height : float or None
        Metres, the top of V-P4L-DH's height search.
    steps : tuple of float
        Metres, V-P4L-DH's grid steps, coarse to fine.
    gravity : (3,) or (N, 3) array or None
        The unit direction of gravity (down) in the camera frame, with `gravity_sigma` (radians).
    gravity_sigma : float or None
    bounds : (2, 3) array-like or None
        ((xmin, ymin, zmin), (xmax, ymax, zmax)) metres, the box the camera is in.
    refine : RefineOptions
        The maximum-likelihood refinement's tunables.

    The scalar fields are checked here (a bad one raises `OptionError` naming it); the arrays,
    whose shapes depend on the batch, when solved.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> options = vlcpose.SolveOptions(sigma_px=0.5)
    >>> options.given()
    {'sigma_px': 0.5}
    >>> result = vlcpose.solve(points, camera, luminaire, options=options)
    >>> result.status, np.round(result.pose.position, 3).tolist()
    ('ok', [3.126, 2.201, 0.359])
    >>> vlcpose.SolveOptions(sigma_px=-1)
    Traceback (most recent call last):
    ...
    vlcpose.errors.OptionError: SolveOptions.sigma_px must be a finite positive number, got -1
    """

    sigma_px: Any = DEFAULT_SIGMA_PX
    max_reprojection: float = DEFAULT_MAX_REPROJECTION
    check_mirror: bool | None = None
    camera_height: Any = None
    room_height: float | None = None
    steps: tuple[float, ...] = DEFAULT_STEPS
    gravity: Any = None
    gravity_sigma: float | None = None
    bounds: Any = None
    refine: RefineOptions = DEFAULT_REFINE

    def __post_init__(self):
        if np.ndim(self.sigma_px) == 0:
            _positive(self.sigma_px, "sigma_px")
        _positive(self.max_reprojection, "max_reprojection")
        if self.check_mirror is not None and not isinstance(self.check_mirror, bool):
            raise OptionError(f"SolveOptions.check_mirror must be True, False or None, got {self.check_mirror!r}")
        if self.room_height is not None:
            _positive(self.room_height, "room_height")
        if self.gravity_sigma is not None:
            _positive(self.gravity_sigma, "gravity_sigma")
        try:
            steps = tuple(float(s) for s in self.steps)
        except (TypeError, ValueError) as exc:
            raise OptionError(f"SolveOptions.steps must be a sequence of metres, got {self.steps!r}") from exc
        for s in steps:
            _positive(s, "steps")
        if not steps or any(b >= a for a, b in zip(steps, steps[1:])):
            raise OptionError(f"SolveOptions.steps must be non-empty and strictly decreasing, got {self.steps!r}")
        object.__setattr__(self, "steps", steps)
        if not isinstance(self.refine, RefineOptions):
            raise OptionError(f"SolveOptions.refine must be a vlcpose.RefineOptions, got {type(self.refine).__name__}")

    def given(self) -> dict[str, Any]:
        """The fields not at their defaults, by name: the keywords a call with these options gives."""
        return {
            f.name: getattr(self, f.name) for f in fields(self) if not _is_default(getattr(self, f.name), f.default)
        }


def _positive(value, name: str) -> None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0):
        raise OptionError(f"SolveOptions.{name} must be a finite positive number, got {value!r}")


def _is_default(value, default) -> bool:
    if value is default:
        return True
    if default is None or isinstance(value, np.ndarray):
        return False
    if isinstance(default, RefineOptions):
        return value == default
    return bool(np.ndim(value) == np.ndim(default) and np.all(np.asarray(value) == np.asarray(default)))


_FIELDS = tuple(f.name for f in fields(SolveOptions))


def merged(options: SolveOptions | None, keywords: dict[str, Any]) -> dict[str, Any]:
    """The options a call gives, by name: `options`' fields given (`SolveOptions.given`) and the
    keywords, which must be fields of SolveOptions and not also given in `options`."""
    unknown = sorted(set(keywords) - set(_FIELDS))
    if unknown:
        raise OptionError(f"unknown options {unknown}: the options are SolveOptions' fields {list(_FIELDS)}")
    if options is None:
        return keywords
    if not isinstance(options, SolveOptions):
        raise OptionError(f"options must be a vlcpose.SolveOptions, got {type(options).__name__}")
    given = options.given()
    both = sorted(set(given) & set(keywords))
    if both:
        names = ", ".join(f"{name}= and options.{name}" for name in both)
        raise OptionError(f"an option given twice, as a keyword and in options: {names}")
    return {**given, **keywords}
