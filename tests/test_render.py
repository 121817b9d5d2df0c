"""The synthetic camera's noise model, where the frame is drawn by a table and where pixel by pixel (sim/render.py)."""

import math

import numpy as np

import vlcpose
from vlcpose.sim import look_at
from vlcpose.sim.render import background_table, render


def _rounded_gaussian(mean, sigma, scale):
    """P(clip(rint(mean + sigma N), 0, scale) = k) for k = 0..scale."""
    cdf = [0.5 * (1 + math.erf((k + 0.5 - mean) / (sigma * math.sqrt(2)))) for k in range(scale)] + [1.0]
    return np.diff(np.concatenate(([0.0], cdf)))


def test_background_table_draws_the_rounded_clipped_gaussian():
    for level, bits in ((0.05, 8), (0.0, 8), (0.3, 10)):
        scale = (1 << bits) - 1
        table = background_table(level, 4000.0, 2.0, bits)
        sigma = scale * math.sqrt(level / 4000.0 + (2.0 / scale) ** 2)
        expected = _rounded_gaussian(level * scale, sigma, scale)
        drawn = np.bincount(table, minlength=scale + 1) / table.size
        assert np.abs(drawn - expected).max() <= 2.0 / table.size, (level, bits)


def test_background_is_the_same_drawn_by_table_or_pixel_by_pixel():
    camera = vlcpose.Camera(400.0, 400.0, 199.5, 149.5, 400, 300)
    luminaire = vlcpose.Luminaire.rectangle(0.6, 0.5, (2.5, 2.5, 3.0))
    position = np.array([2.5, 2.5, 1.2])
    pose = vlcpose.Pose(look_at(position[None], luminaire.center[None], np.array([0.0]))[0], position)
    frames = render(camera, luminaire, pose, np.arange(30) / 100.0, np.ones(412, np.uint8), 40.0, seed=5).frames
    corners = camera.project(pose.world_to_camera(luminaire.vertices_world))
    low, high = corners.min(axis=0).astype(int), corners.max(axis=0).astype(int)
    # Between the four LEDs the light is the background's, yet drawn pixel by pixel (inside the
    # luminaire's box); the image's first rows are far from it, drawn from the table.
    middle = frames[:, low[1] + 20: high[1] - 20, low[0] + 20: high[0] - 20].astype(float)
    far = frames[:, : low[1] - 30].astype(float)
    assert middle.size > 100_000 and far.size > 100_000
    mean, sigma = 0.05 * 255, 255 * math.sqrt(0.05 / 4000.0 + (2.0 / 255) ** 2)
    for pixels in (middle, far):
        assert abs(pixels.mean() - mean) < 0.03 and abs(pixels.std() - sigma) < 0.03
