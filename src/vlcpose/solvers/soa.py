"""Flat structure-of-arrays records: field f of record i at f * stride + i.

With the stride a compile-time constant, the compiler sees that no record's fields overlap
another's, and a loop over records that reads and writes them runs in SIMD instructions
(`luminaire_starts.block_starts`, `lockstep`'s lanes). Small tuples in and out, inlined.

A record's fields are declared once, by their sizes, in `layout`: the offsets follow from them.
"""

import itertools

from numba import njit

from ..jit.flags import INLINED


def layout(*sizes, first=0):
    """The offsets of consecutive fields of the sizes given, from `first`, then where the last
    one ends: `A, B, END = layout(9, 3)` gives A = 0, B = 9, END = 12."""
    return tuple(itertools.accumulate(sizes, initial=first))


@njit(**INLINED)
def get(a, field, i, stride):
    return a[field * stride + i]


@njit(**INLINED)
def get3(a, field, i, stride):
    return a[field * stride + i], a[(field + 1) * stride + i], a[(field + 2) * stride + i]


@njit(**INLINED)
def get6(a, field, i, stride):
    return get3(a, field, i, stride) + get3(a, field + 3, i, stride)


@njit(**INLINED)
def get9(a, field, i, stride):
    return get3(a, field, i, stride) + get3(a, field + 3, i, stride) + get3(a, field + 6, i, stride)


@njit(**INLINED)
def get21(a, field, i, stride):
    return get9(a, field, i, stride) + get9(a, field + 9, i, stride) + get3(a, field + 18, i, stride)


@njit(**INLINED)
def put3(a, field, i, stride, values):
    a[field * stride + i] = values[0]
    a[(field + 1) * stride + i] = values[1]
    a[(field + 2) * stride + i] = values[2]


@njit(**INLINED)
def put6(a, field, i, stride, values):
    put3(a, field, i, stride, values[0:3])
    put3(a, field + 3, i, stride, values[3:6])


@njit(**INLINED)
def put9(a, field, i, stride, values):
    put3(a, field, i, stride, values[0:3])
    put3(a, field + 3, i, stride, values[3:6])
    put3(a, field + 6, i, stride, values[6:9])


@njit(**INLINED)
def put21(a, field, i, stride, values):
    put9(a, field, i, stride, values[0:9])
    put9(a, field + 9, i, stride, values[9:18])
    put3(a, field + 18, i, stride, values[18:21])
