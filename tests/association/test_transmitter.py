"""The transmitter (association/transmitter.py): the light summed around a vertex, and the corner
whose light changes, told from noise and from a panel's steady light."""

import numpy as np

from vlcpose.association.transmitter import SIGNAL_RADIUS, transmitter_of, vertex_brightness


def _frames(flashing, steady=100.0, swing=60.0, count=12, seed=0):
    """(count, 40, 40) frames of four lit corners, the one at index `flashing` keyed on and off."""
    rng = np.random.default_rng(seed)
    frames = rng.normal(10.0, 1.0, (count, 40, 40))
    corners = np.array([[8.0, 8.0], [30.0, 8.0], [30.0, 30.0], [8.0, 30.0]])
    for k, (u, v) in enumerate(corners.astype(int)):
        level = steady + (swing * (np.arange(count) % 2) if k == flashing else 0.0)
        frames[:, v - 1 : v + 2, u - 1 : u + 2] += np.asarray(level).reshape(-1, 1, 1)
    return frames, corners


def test_the_light_around_each_vertex_is_summed_and_nan_outside_the_frames():
    frames, corners = _frames(flashing=2)
    light = vertex_brightness(frames, np.vstack([corners[:3], [[39.0, 20.0]]]), (0, 0))
    window = (2 * SIGNAL_RADIUS + 1) ** 2
    assert light.shape == (4, frames.shape[0]) and np.isnan(light[3]).all()
    expected = frames[:, 5:12, 5:12].reshape(frames.shape[0], -1).sum(axis=1)
    np.testing.assert_allclose(light[0], expected)
    assert np.ptp(light[2]) > 50 * 9 and np.ptp(light[0]) < window * 2


def test_the_transmitter_is_the_corner_whose_light_changes_and_none_when_all_are_steady():
    frames, corners = _frames(flashing=3)
    points = np.vstack([corners, [19.0, 19.0]])  # the four corners, then the centre
    assert transmitter_of(vertex_brightness(frames, points, (0, 0))) == 3
    # Read from a list of images, patch by patch, the same.
    assert transmitter_of(vertex_brightness(list(frames), points, (0, 0))) == 3
    steady, _ = _frames(flashing=3, swing=0.0)
    assert transmitter_of(vertex_brightness(steady, points, (0, 0))) == -1
    # A corner unknown (NaN) is read as NaN and never chosen.
    unknown = points.copy()
    unknown[3] = np.nan
    assert np.isnan(vertex_brightness(frames, unknown, (0, 0))[3]).all()
    assert transmitter_of(vertex_brightness(frames, unknown, (0, 0))) == -1
