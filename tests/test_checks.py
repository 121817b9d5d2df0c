"""The argument checks the public entry points share (_checks.py): what each returns, and each
error naming the argument and what is wrong."""

import numpy as np
import pytest

from vlcpose.checks import (
    GRAVITY_SIGMA_RANGE,
    as_float_array,
    finite,
    gravity_sigma_of,
    positive_scalar,
    prefixed,
    trailing_shape,
)
from vlcpose.errors import NonFiniteError, OptionError, ShapeError, SiteError


def test_as_float_array_gives_float64_and_passes_a_float_array_through():
    floats = np.arange(3.0)
    assert as_float_array(floats, "x") is floats
    for value in (np.arange(3), [1, 2, 3], np.arange(3, dtype=np.float32)):
        converted = as_float_array(value, "x")
        assert converted.dtype == np.float64 and converted.tolist() == [float(v) for v in value]
    with pytest.raises(ShapeError, match=r"^points must be a numeric array, got str$"):
        as_float_array("abc", "points")
    with pytest.raises(ShapeError, match=r"^points must be a numeric array, got list$"):
        as_float_array([[1, 2], [3]], "points")


def test_trailing_shape_takes_one_or_a_batch_and_names_what_it_expected():
    single = np.zeros((4, 2))
    assert trailing_shape(single, "points", (4, 2)) is single
    batch = trailing_shape(np.zeros((5, 4, 2), dtype=np.int64), "points", (4, 2))
    assert batch.shape == (5, 4, 2) and batch.dtype == np.float64
    exact = trailing_shape(np.zeros((4, 2), dtype=np.int64), "points", (4, 2))
    assert exact.dtype == np.float64
    with pytest.raises(ShapeError, match=r"^points must have shape \(4, 2\) or \(N, 4, 2\), got \(3, 2\)$"):
        trailing_shape(np.zeros((3, 2)), "points", (4, 2))
    with pytest.raises(ShapeError, match=r"^lines must have shape \(4, 3\), got \(2, 4, 3\)$"):
        trailing_shape(np.zeros((2, 4, 3)), "lines", (4, 3), batch=False)


def test_finite_and_positive_scalar_name_the_argument():
    values = np.array([1.0, 2.0])
    assert finite(values, "x") is values
    with pytest.raises(NonFiniteError, match=r"^sigma_px must be finite, found NaN or infinity$"):
        finite(np.array([1.0, np.inf]), "sigma_px")
    assert positive_scalar("2.5", "rate") == 2.5 and positive_scalar(np.float32(3), "rate") == 3.0
    with pytest.raises(ShapeError, match=r"^rate must be a number, got 'fast'$"):
        positive_scalar("fast", "rate")
    for bad in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(NonFiniteError, match=r"^rate must be a finite positive number, got "):
            positive_scalar(bad, "rate")


def test_gravity_sigma_lies_in_its_range_ends_included():
    low, high = GRAVITY_SIGMA_RANGE
    assert gravity_sigma_of(low) == low and gravity_sigma_of(high) == high and gravity_sigma_of("0.01") == 0.01
    for bad in (low / 2, 1.5 * high):
        with pytest.raises(OptionError, match=rf"^gravity_sigma must be between {low} and {high} radians, got "):
            gravity_sigma_of(bad)
    with pytest.raises(OptionError, match=r"^sigma_g must be between"):
        gravity_sigma_of(2.0, "sigma_g")
    with pytest.raises(NonFiniteError, match=r"^gravity_sigma must be a finite positive number"):
        gravity_sigma_of(-1.0)


def test_prefixed_names_the_place_of_an_inner_error():
    with pytest.raises(SiteError, match=r"^site.yaml, luminaire 3: x must be finite, found NaN or infinity$") as caught:
        with prefixed(SiteError, "site.yaml, luminaire 3"):
            finite(np.array([np.nan]), "x")
    assert isinstance(caught.value.__cause__, NonFiniteError)
    with pytest.raises(KeyError):  # not ours: left as it is
        with prefixed(SiteError, "site.yaml"):
            raise KeyError("x")
