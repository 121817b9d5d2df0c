"""What a camera knows besides its image: the direction of gravity an IMU measures, and the box
(a room) it is in. The checks of `solve`'s and `solve_points`' `gravity=`, `gravity_sigma=` and
`bounds=`, and their form for the compiled solvers (`optim/refinement.py` states the prior's
cost, `optim/minima.py` the bounds' rule).

Pure Python, imported by no compiled module: an edit here keeps the compiled cache (`jit_cache`).
"""

from __future__ import annotations

import numpy as np

from ..checks import as_float_array, gravity_sigma_of
from ..errors import OptionError
from .optim.minima import UNBOUNDED

# How far from unit length a gravity direction may be: a reading normalised in single precision,
# or to a few digits in a file, is within it; a raw accelerometer reading (9.8 m/s^2) is not.
UNIT_TOLERANCE = 1e-3


def gravity_priors(gravity, gravity_sigma, n: int, sigma_px: float) -> np.ndarray | None:
    """The gravity prior of each of n scenes as the compiled solvers read it (`refinement.prior_of`):
    (N, 4), the unit down direction in the camera frame, then the weight sigma_px / gravity_sigma
    that puts the prior's angle in the pixels' units; None when neither is given.

    gravity: (3,) for every scene or (n, 3), the direction of gravity (down) in the camera frame,
    unit within UNIT_TOLERANCE (renormalised here); gravity_sigma: radians, its standard
    deviation per axis across the direction. One without the other is refused."""
    if gravity is None and gravity_sigma is None:
        return None
    if gravity is None:
        raise OptionError("gravity_sigma was given without gravity= (the camera-frame direction of gravity)")
    if gravity_sigma is None:
        raise OptionError("gravity= needs gravity_sigma=, its standard deviation in radians")
    sigma = gravity_sigma_of(gravity_sigma)
    try:
        down = as_float_array(gravity, "gravity")
    except Exception as exc:
        raise OptionError(f"gravity must be a (3,) or ({n}, 3) array of numbers, got {type(gravity).__name__}") from exc
    if down.shape not in ((3,), (n, 3)):
        raise OptionError(f"gravity must have shape (3,) or ({n}, 3), got {down.shape}")
    if not np.all(np.isfinite(down)):
        raise OptionError("gravity must be finite, found NaN or infinity")
    norm = np.linalg.norm(down, axis=-1)
    if not np.all(np.abs(norm - 1.0) <= UNIT_TOLERANCE):
        worst = float(np.max(np.abs(norm - 1.0)))
        raise OptionError(
            f"gravity must be a unit direction (within {UNIT_TOLERANCE}): normalise the accelerometer"
            f" reading; a norm is {1.0 + worst if np.max(norm) > 1 else 1.0 - worst:.6g}"
        )
    priors = np.empty((n, 4))
    priors[:, :3] = np.broadcast_to(down / norm[..., None], (n, 3))
    priors[:, 3] = sigma_px / sigma
    return priors


def bounds_box(bounds) -> tuple[float, ...]:
    """`bounds=` ((xmin, ymin, zmin), (xmax, ymax, zmax)), metres in the world, as the compiled
    solvers' 6-tuple; `UNBOUNDED` for None. An infinite bound leaves that side open. A minimum
    counts as outside when it is outside by more than `minima.BOUNDS_SIGMAS` of its own
    position's standard deviations."""
    if bounds is None:
        return UNBOUNDED
    try:
        box = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OptionError(f"bounds must be ((xmin, ymin, zmin), (xmax, ymax, zmax)), got {bounds!r}") from exc
    if box.shape != (2, 3):
        raise OptionError(f"bounds must be ((xmin, ymin, zmin), (xmax, ymax, zmax)), shape (2, 3), got {box.shape}")
    if np.isnan(box).any():
        raise OptionError("bounds must not hold NaN")
    if not np.all(box[0] < box[1]):
        raise OptionError(f"bounds: each minimum must be below its maximum, got {box.tolist()}")
    return tuple(float(v) for v in box.reshape(-1))
