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


def test_lit_pixels_and_the_background_have_the_model_noise():
    camera = vlcpose.Camera(400.0, 400.0, 199.5, 149.5, 400, 300)
    luminaire = vlcpose.Luminaire.rectangle(0.6, 0.5, (2.5, 2.5, 3.0))
    position = np.array([2.5, 2.5, 1.2])
    pose = vlcpose.Pose(look_at(position[None], luminaire.center[None], np.array([0.0]))[0], position)
    frames = render(
        camera, luminaire, pose, np.arange(30) / 100.0, np.ones(412, np.uint8), 40.0, mode="panel", seed=5
    ).frames
    corners = camera.project(pose.world_to_camera(luminaire.vertices_world))
    low, high = corners.min(axis=0).astype(int), corners.max(axis=0).astype(int)
    # Inside the panel the light is exposed pixel by pixel; the image's first rows are far from
    # it, drawn from the background's table.
    inside = frames[:, low[1] + 20 : high[1] - 20, low[0] + 20 : high[0] - 20].astype(float)
    far = frames[:, : low[1] - 30].astype(float)
    assert inside.size > 100_000 and far.size > 100_000
    for pixels, level in ((inside, 0.05 + 0.55), (far, 0.05)):
        mean, sigma = level * 255, 255 * math.sqrt(level / 4000.0 + (2.0 / 255) ** 2)
        assert abs(pixels.mean() - mean) < 0.03 and abs(pixels.std() - sigma) < 0.03, level
