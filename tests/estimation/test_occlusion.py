"""Hidden vertices recovered from edge lines (occlusion.py; Section V, Fig. 2)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import vlcpose
from vlcpose.sim import random_scenes

from ..conftest import position_error, scenes


def edge_lines(pixels):
    """Lines l12, l23, l34, l41 through noise-free pixel pairs, (N, 4, 3)."""
    h = np.concatenate((pixels, np.ones(pixels.shape[:-1] + (1,))), axis=-1)
    return np.cross(h, np.roll(h, -1, axis=-2))


@given(scenes(), st.integers(0, 3))
def test_hidden_vertex_recovery_is_exact(s, hidden):
    points = s.pixels.copy()
    points[:, hidden] = np.nan
    occluded = vlcpose.solve(points, s.camera, s.luminaire, edge_lines=edge_lines(s.pixels))
    clear = vlcpose.solve(s.pixels, s.camera, s.luminaire)
    np.testing.assert_allclose(occluded.points, s.pixels, atol=1e-9)
    np.testing.assert_allclose(occluded.pose.position, clear.pose.position, atol=1e-9)
    np.testing.assert_array_equal(occluded.status, clear.status)


def test_p2_hidden_as_fig_2_single_scene():
    s = random_scenes(1, seed=12)
    points = s.pixels[0].copy()
    points[1] = np.nan
    result = vlcpose.solve(points, s.camera, s.luminaire, edge_lines=edge_lines(s.pixels[0]))
    assert result.ok
    assert position_error(result, s)[0] < 1e-9


def test_hidden_vertex_without_lines_raises():
    s = random_scenes(1, seed=13)
    points = s.pixels[0].copy()
    points[2] = np.nan
    with pytest.raises(vlcpose.OcclusionError, match="P3"):
        vlcpose.solve(points, s.camera, s.luminaire)


def test_missing_adjacent_line_raises_naming_it():
    s = random_scenes(1, seed=14)
    points = s.pixels[0].copy()
    points[1] = np.nan
    lines = edge_lines(s.pixels[0])
    lines[1] = np.nan
    with pytest.raises(vlcpose.OcclusionError, match="l23"):
        vlcpose.solve(points, s.camera, s.luminaire, edge_lines=lines)


def test_half_nan_vertex_raises():
    s = random_scenes(1, seed=15)
    points = s.pixels[0].copy()
    points[1, 0] = np.nan
    with pytest.raises(vlcpose.NonFiniteError, match="points"):
        vlcpose.solve(points, s.camera, s.luminaire)


def test_parallel_adjacent_lines_make_the_scene_degenerate():
    s = random_scenes(2, seed=16)
    points = s.pixels.copy()
    points[0, 1] = np.nan
    lines = edge_lines(s.pixels)
    lines[0, 1] = lines[0, 0]
    result = vlcpose.solve(points, s.camera, s.luminaire, edge_lines=lines)
    assert list(result.status) == ["degenerate", "ok"]
