"""Synthetic camera frames of a luminaire whose P1 LED carries the VLC chip stream.

Light model: a panel is a bright quadrilateral whose edges are antialiased by the signed
distance of each pixel centre to the (undistorted) edge lines; point LEDs are Gaussian spots
integrated over each pixel's area. The LED at P1 (a spot on the panel's corner in panel mode)
is modulated by the chips, integrated over the exposure (vlc.channel.on_fraction). Then a
Gaussian defocus blur, photon noise (Gaussian with the Poisson variance, exact to a fraction of
a DN at these counts) and read noise, and quantisation to `bits`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..camera import Camera
from ..capture import Capture
from ..errors import OptionError
from ..luminaire import Luminaire
from ..pose import Pose
from ..vlc.channel import on_fraction


@njit(cache=True)
def _erf_cdf(x):
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


@njit(cache=True)
def _add_spot(image, u, v, sigma, amplitude, row0, col0):
    """Adds a pixel-integrated Gaussian spot centred at full-frame pixel (u, v)."""
    radius = int(math.ceil(5 * sigma)) + 1
    rows, cols = image.shape
    for r in range(int(v) - radius, int(v) + radius + 1):
        rr = r - row0
        if rr < 0 or rr >= rows:
            continue
        wy = _erf_cdf((r + 0.5 - v) / sigma) - _erf_cdf((r - 0.5 - v) / sigma)
        for c in range(int(u) - radius, int(u) + radius + 1):
            cc = c - col0
            if cc < 0 or cc >= cols:
                continue
            wx = _erf_cdf((c + 0.5 - u) / sigma) - _erf_cdf((c - 0.5 - u) / sigma)
            image[rr, cc] += amplitude * wx * wy


def _panel(camera: Camera, vertices_pixels_ideal: np.ndarray, region) -> np.ndarray:
    """Coverage in [0, 1] of the quadrilateral over the pixels of `region` (row0, row1, col0, col1)."""
    row0, row1, col0, col1 = region
    rows, cols = np.mgrid[row0:row1, col0:col1]
    pixels = np.stack((cols, rows), axis=-1).astype(float)
    rays = camera.rays(pixels)  # undistorted: the edges are straight lines there
    ideal = np.stack((camera.fx * rays[..., 0] + camera.cx, camera.fy * rays[..., 1] + camera.cy), axis=-1)
    p = vertices_pixels_ideal
    d1, d2 = p[2] - p[0], p[3] - p[1]
    area = 0.5 * (d1[0] * d2[1] - d1[1] * d2[0])
    inside = np.full(ideal.shape[:-1], np.inf)
    for i in range(4):
        a, b = p[i], p[(i + 1) % 4]
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge) * np.sign(area)
        inside = np.minimum(inside, (ideal - a) @ normal)
    return np.clip(inside + 0.5, 0.0, 1.0)


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return image
    import cv2

    return cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)


def _occlude(image: np.ndarray, occluder, region, level: float) -> np.ndarray:
    if occluder is None:
        return image
    import cv2

    mask = np.zeros(image.shape, dtype=np.uint8)
    polygon = np.round((np.asarray(occluder, float) - (region[2], region[0])) * 16).astype(np.int32)
    cv2.fillPoly(mask, [polygon], 1, lineType=cv2.LINE_AA, shift=4)
    return np.where(mask > 0, level, image)


def render(camera: Camera, luminaire: Luminaire, poses: Pose, times, chips, chip_rate: float, *,
           mode: str = "leds", exposure: float | None = None, blur_px: float = 0.8, led_sigma_px: float = 1.2,
           led_peak: float = 0.8, panel_level: float = 0.55, background: float = 0.05, full_well: float = 4000.0,
           read_noise_dn: float = 2.0, bits: int = 8, occluder=None, roi=None, seed: int = 0) -> Capture:
    """Frames of `luminaire` seen from `poses` (one, or one per time) at `times` (T,) seconds.

    mode: "leds" (four point LEDs) or "panel" (a bright quadrilateral with the P1 LED on its
    corner). Levels are fractions of full scale; full_well: electrons at full scale (photon
    noise); read_noise_dn: in output units; bits: 8 to 12. occluder: a polygon (K, 2) in pixels
    drawn in front at the background level. roi: (row0, row1, col0, col1): frames are that region
    and the capture carries a full key frame (the first pose, LED on) for the geometry.
    """
    if mode not in ("leds", "panel"):
        raise OptionError(f"mode must be 'leds' or 'panel', got {mode!r}")
    if not 8 <= bits <= 12:
        raise OptionError(f"bits must be between 8 and 12, got {bits}")
    times = np.asarray(times, dtype=float)
    rotation = np.broadcast_to(poses.rotation, (times.size, 3, 3))
    position = np.broadcast_to(poses.position, (times.size, 3))
    exposure = 0.5 * np.median(np.diff(times)) if exposure is None and times.size > 1 else (exposure or 1e-3)
    rng = np.random.default_rng(seed)
    start = -rng.uniform(0.0, len(chips) / chip_rate)
    levels = on_fraction(np.asarray(chips, np.uint8), chip_rate, start, times, exposure)
    full = (0, camera.height, 0, camera.width)
    region = full if roi is None else tuple(int(v) for v in roi)
    scale = (1 << bits) - 1
    cache = {}

    def components(k, area):
        key = (rotation[k].tobytes(), position[k].tobytes(), area)
        if key not in cache:
            pose = Pose(np.array(rotation[k]), np.array(position[k]))
            vertices_camera = pose.world_to_camera(luminaire.vertices_world)
            pixels = camera.project(vertices_camera)
            ideal = np.stack((camera.fx * vertices_camera[:, 0] / vertices_camera[:, 2] + camera.cx,
                              camera.fy * vertices_camera[:, 1] / vertices_camera[:, 2] + camera.cy), axis=-1)
            height, width = area[1] - area[0], area[3] - area[2]
            steady = np.full((height, width), background)
            spot = np.zeros((height, width))
            if mode == "panel":
                # Coverage only over the panel's bounding box (with a margin for the distortion).
                r0 = int(np.clip(np.floor(pixels[:, 1].min()) - 4, area[0], area[1]))
                r1 = int(np.clip(np.ceil(pixels[:, 1].max()) + 5, area[0], area[1]))
                c0 = int(np.clip(np.floor(pixels[:, 0].min()) - 4, area[2], area[3]))
                c1 = int(np.clip(np.ceil(pixels[:, 0].max()) + 5, area[2], area[3]))
                if r1 > r0 and c1 > c0:
                    box = (r0, r1, c0, c1)
                    steady[r0 - area[0]: r1 - area[0], c0 - area[2]: c1 - area[2]] += \
                        panel_level * _panel(camera, ideal, box)
            else:
                for i in (1, 2, 3):
                    _add_spot(steady, pixels[i, 0], pixels[i, 1], led_sigma_px, led_peak * 2 * np.pi * led_sigma_px**2,
                              area[0], area[2])
            _add_spot(spot, pixels[0, 0], pixels[0, 1], led_sigma_px, led_peak * 2 * np.pi * led_sigma_px**2,
                      area[0], area[2])
            cache[key] = (steady, spot)
        return cache[key]

    def expose(light, area):
        light = _occlude(_blur(light, blur_px), occluder, area, background)
        # Photon noise at these counts is Gaussian to within a fraction of a DN: one draw serves
        # photon and read noise, with variance light / full_well + (read / scale)^2.
        sigma = np.sqrt(np.clip(light, 0, None) / full_well + (read_noise_dn / scale) ** 2)
        value = (light + sigma * rng.standard_normal(light.shape, dtype=np.float32)) * scale
        return np.clip(np.rint(value), 0, scale).astype(np.uint8 if bits == 8 else np.uint16)

    frames = np.empty((times.size, region[1] - region[0], region[3] - region[2]),
                      dtype=np.uint8 if bits == 8 else np.uint16)
    for k in range(times.size):
        steady, spot = components(k, region)
        frames[k] = expose(steady + levels[k] * spot, region)
    key_frame = None
    if roi is not None:
        steady, spot = components(0, full)
        key_frame = expose(steady + spot, full)
    return Capture(frames, times, camera, chip_rate, key_frame, None if roi is None else (region[0], region[2]),
                   Pose(np.array(rotation), np.array(position)), luminaire)
