"""Argument checks shared by the public entry points; each raises an error of ours naming the argument."""

import math
from contextlib import contextmanager

import numpy as np

from .errors import NonFiniteError, OptionError, ShapeError, VlcposeError

_FLOAT = np.dtype(float)


def as_float_array(value, name: str) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype is _FLOAT:
        return value
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric array, got {type(value).__name__}") from exc
    return array


def trailing_shape(value, name: str, shape: tuple[int, ...], batch: bool = True) -> np.ndarray:
    """Return `value` as float with trailing dimensions `shape`, optionally one leading batch axis."""
    if type(value) is np.ndarray and value.dtype is _FLOAT and value.shape == shape:
        return value  # the common case (one scene of a solver call), without the general checks
    array = as_float_array(value, name)
    ok_single = array.shape == shape
    ok_batch = batch and array.ndim == len(shape) + 1 and array.shape[1:] == shape
    if not (ok_single or ok_batch):
        expected = f"{shape} or (N, {', '.join(map(str, shape))})" if batch else f"{shape}"
        raise ShapeError(f"{name} must have shape {expected}, got {array.shape}")
    return array


def finite(array: np.ndarray, name: str) -> np.ndarray:
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name} must be finite, found NaN or infinity")
    return array


def positive_scalar(value, name: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(number) or number <= 0:
        raise NonFiniteError(f"{name} must be a finite positive number, got {value!r}")
    return number


# The gravity prior's standard deviation, radians: below a microradian its weight in the normal
# equations would swamp the pixels' past what double precision keeps of them; above a radian the
# direction is no Gaussian about its measurement (and tells the pose nothing a luminaire's image does not).
GRAVITY_SIGMA_RANGE = (1e-6, 1.0)


def gravity_sigma_of(value, name: str = "gravity_sigma") -> float:
    """A gravity prior's standard deviation, radians, checked to lie in GRAVITY_SIGMA_RANGE."""
    sigma = positive_scalar(value, name)
    low, high = GRAVITY_SIGMA_RANGE
    if not low <= sigma <= high:
        raise OptionError(f"{name} must be between {low} and {high} radians, got {value!r}")
    return sigma


@contextmanager
def prefixed(error: type[VlcposeError], where: str):
    """Every error of ours raised within, raised again as `error` with "`where`: " before its
    message: the place (a file, an entry of it) that the inner check cannot know."""
    try:
        yield
    except VlcposeError as exc:
        raise error(f"{where}: {exc}") from exc
