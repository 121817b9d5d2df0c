"""The helpers' compile options (`compiled.py`): the check that a helper compiled without
reference counting returns no array, which the build runs on everything it compiles."""

import sys

import numpy as np
from numba import njit, types

from vlcpose.jit.flags import COUNTING, INLINED, borrowing_array_returns

# Not cached: the tests' folder keeps no compiled code.
_BORROWING = dict(INLINED, cache=False)
_COUNTING = dict(COUNTING, cache=False)
_VECTOR = types.float64[::1]


# Numba refuses a new view returned on its own without counting, but not these two.
@njit(**_BORROWING)
def _borrowed_argument(a):
    return a


@njit(**_BORROWING)
def _borrowed_pair(a):
    return a[0] + a[1], (a[0], a[1:])


@njit(**_BORROWING)
def _borrowed_sum(a):
    return a[0] + a[1], (a[0], a[1])


@njit(**_COUNTING)
def _counted_view(a):
    return a[1:]


def test_a_borrowing_helper_that_returns_an_array_is_named_and_the_others_are_not():
    # Compiled, never run: run, the first two would free what their callers hold.
    for helper in (_borrowed_argument, _borrowed_pair, _borrowed_sum, _counted_view):
        helper.compile((_VECTOR,))
    found = borrowing_array_returns([sys.modules[__name__]])
    assert [entry.split("(")[0] for entry in found] == [f"{__name__}._borrowed_argument", f"{__name__}._borrowed_pair"]
    assert all("array(float64" in entry for entry in found)


def test_a_borrowing_helper_gives_the_same_values_as_a_counting_one_and_leaves_the_array_alone():
    a = np.arange(4.0)
    before = sys.getrefcount(a)
    assert _borrowed_sum(a) == (1.0, (0.0, 1.0))
    assert sys.getrefcount(a) == before
    np.testing.assert_array_equal(_counted_view(a), a[1:])
