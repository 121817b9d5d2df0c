"""Vertex order and direction (association/order.py): the cyclic relabellings of one luminaire's
vertices, their edge lines, and a ceiling's panels turned one way."""

import numpy as np
import pytest

from vlcpose.association.order import align, cyclic, lines_for, oriented, shift_to
from vlcpose.vision.luminaires import Panel


def test_cyclic_orders_start_at_the_transmitter_either_way_round():
    assert cyclic(1, False).tolist() == [1, 2, 3, 0]
    assert cyclic(1, True).tolist() == [1, 0, 3, 2]


@pytest.mark.parametrize("shift, reverse", [(s, r) for s in range(4) for r in (False, True)])
def test_align_finds_the_relabelling_that_brings_a_window_back_to_the_last(shift, reverse):
    previous = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 6.0], [0.0, 6.0]])
    # The same corners a pixel away, listed from another corner and perhaps the other way round.
    current = np.empty_like(previous)
    current[cyclic(shift, reverse)] = previous + 1.0
    order = align(previous, current)
    np.testing.assert_allclose(current[order], previous + 1.0)


def test_edge_lines_follow_the_relabelled_vertices():
    lines = np.arange(12.0).reshape(4, 3)  # l12, l23, l34, l41 of the image's order
    order = cyclic(1, True)  # 1, 0, 3, 2: its first edge joins 1 and 0, the image's l12
    relabelled = lines_for(order, lines)
    np.testing.assert_array_equal(relabelled, lines[[0, 3, 2, 1]])
    assert lines_for(order, None) is None


def test_shift_to_is_the_roll_that_matches_the_last_window_and_none_without_a_shared_corner():
    previous = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 6.0], [0.0, 6.0]])
    assert shift_to(previous, np.roll(previous, 1, axis=0)) == 1
    assert shift_to(previous, np.full((4, 2), np.nan)) == -1


@pytest.mark.parametrize("known", [[0, 1, 2, 3], [0, 3], [0, 1], [2, 3], [1, 2, 3], [3, 0, 1]])
def test_the_corners_are_turned_one_way_whichever_of_them_are_known(known):
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])  # counter-clockwise in (u, v)
    for corners in (square, square[::-1]):
        masked = np.full((4, 2), np.nan)
        masked[known] = corners[known]
        panel = Panel(masked, np.zeros(4, bool), np.array([5.0, 4.0]), 100.0, (0, 10, 0, 10))
        out = oriented(panel) - (5.0, 5.0)
        following = np.roll(out, -1, axis=0)
        turn = out[:, 0] * following[:, 1] - out[:, 1] * following[:, 0]
        assert np.nansum(turn) > 0, (known, corners.tolist())
