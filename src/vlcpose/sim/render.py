"""Synthetic camera frames of a luminaire whose P1 LED carries the VLC chip stream.

Light model: a panel is a bright quadrilateral whose edges are antialiased by the signed
distance of each pixel centre to the (undistorted) edge lines; point LEDs are Gaussian spots
integrated over each pixel's area. The LED at P1 (a spot on the panel's corner in panel mode)
is modulated by the chips, integrated over the exposure (vlc.channel.on_fraction). Then a
Gaussian defocus blur, photon noise (Gaussian with the Poisson variance, exact to a fraction of
a DN at these counts) and read noise, and quantisation to `bits`.

Speed: the light is the background's alone outside the luminaire's bounding box (with room for
the spots and the blur), so only that patch is modelled, once per pose, and of it only the pixels
that some light reaches (the spots, the panel) are exposed pixel by pixel; blur and occluder are
linear in the LED's level, so a frame only scales the blurred spot. Every other pixel is drawn
from its quantised distribution through a table, a few times faster than a Gaussian draw,
rounding and clipping (docs/performance.md, "Behind the comments" 17).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numba import njit

from ..errors import OptionError
from ..model.camera import Camera
from ..model.capture import Capture
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..vlc.channel import on_fraction

# Light below this fraction of full scale (a thousandth of a DN at 12 bits) is no light: such a
# pixel is the background's and is drawn from the table.
_DARK = 1e-7
# Resolution of the background's sampling table: each output level's probability is exact to
# 2^-16, far below what a capture of a few million pixels per frame could show.
_TABLE_BITS = 16


@njit(cache=True)
def _erf_cdf(x):
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def _spot_radius(sigma: float) -> int:
    """Pixels either side of a spot's centre that _add_spot touches."""
    return int(math.ceil(5 * sigma)) + 1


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


def _blur_radius(sigma: float) -> int:
    """Half the width of the blur's kernel: it reaches four standard deviations."""
    return int(math.ceil(4 * sigma))


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return image
    import cv2

    size = 2 * _blur_radius(sigma) + 1
    return cv2.GaussianBlur(image, (size, size), sigma, borderType=cv2.BORDER_REPLICATE)


def _occluded(occluder, box) -> np.ndarray | None:
    """Mask of the pixels of `box` (row0, row1, col0, col1) behind the polygon `occluder`, or None."""
    if occluder is None:
        return None
    import cv2

    mask = np.zeros((box[1] - box[0], box[3] - box[2]), dtype=np.uint8)
    polygon = np.round((np.asarray(occluder, float) - (box[2], box[0])) * 16).astype(np.int32)
    cv2.fillPoly(mask, [polygon], 1, lineType=cv2.LINE_AA, shift=4)
    return mask > 0


def _patch(pixels: np.ndarray, margin: int, camera: Camera):
    """(row0, row1, col0, col1): the box of the sensor within `margin` pixels of the points
    (4, 2); empty when they lie off the sensor."""
    low = np.floor(pixels.min(axis=0)).astype(int) - margin
    high = np.ceil(pixels.max(axis=0)).astype(int) + margin + 1
    r0, r1 = (int(np.clip(v, 0, camera.height)) for v in (low[1], high[1]))
    c0, c1 = (int(np.clip(v, 0, camera.width)) for v in (low[0], high[0]))
    return r0, max(r0, r1), c0, max(c0, c1)


def background_table(level: float, full_well: float, read_noise_dn: float, bits: int) -> np.ndarray:
    """(2^16,) output values: indexed by a uniform 16-bit integer, the quantised pixel of a
    uniform `level` (fraction of full scale) with the model's photon and read noise."""
    scale = (1 << bits) - 1
    mean = level * scale
    sigma = scale * math.sqrt(level / full_well + (read_noise_dn / scale) ** 2)
    # P(output <= k) for the rounding of a Gaussian, clipped to [0, scale].
    cdf = np.array([_erf_cdf((k + 0.5 - mean) / sigma) for k in range(scale)] + [1.0])
    u = (np.arange(1 << _TABLE_BITS) + 0.5) / (1 << _TABLE_BITS)
    return np.searchsorted(cdf, u, side="right").astype(np.uint8 if bits == 8 else np.uint16)


@dataclass(frozen=True)
class Sensor:
    """The sensor both renderers model: levels are fractions of full scale, quantised to `bits`
    (8 to 12); full_well: electrons at full scale (photon noise); read_noise_dn: in output units;
    background: the uniform level of every pixel no light reaches."""

    bits: int
    background: float
    full_well: float
    read_noise_dn: float

    def __post_init__(self):
        if not 8 <= self.bits <= 12:
            raise OptionError(f"bits must be between 8 and 12, got {self.bits}")

    @property
    def scale(self) -> int:
        return (1 << self.bits) - 1

    @property
    def dtype(self):
        return np.uint8 if self.bits == 8 else np.uint16

    @cached_property
    def table(self) -> np.ndarray:
        return background_table(self.background, self.full_well, self.read_noise_dn, self.bits)

    def background_frame(self, area, rng) -> np.ndarray:
        """A frame of `area` (row0, row1, col0, col1) of background alone, drawn from `table`."""
        return self.table[rng.integers(0, 1 << _TABLE_BITS, (area[1] - area[0], area[3] - area[2]), dtype=np.uint16)]

    def expose(self, lit: np.ndarray, rng) -> np.ndarray:
        """The output values of pixels lit to `lit` (fractions of full scale)."""
        # Photon noise at these counts is Gaussian to within a fraction of a DN: one draw serves
        # photon and read noise, with variance light / full_well + (read / scale)^2.
        sigma = np.sqrt(np.clip(lit, 0, None) / self.full_well + (self.read_noise_dn / self.scale) ** 2)
        value = (lit + sigma * rng.standard_normal(lit.shape, dtype=np.float32)) * self.scale
        return np.clip(np.rint(value), 0, self.scale).astype(self.dtype)


def timeline(poses: Pose, times, exposure: float | None):
    """times (T,) as floats, the pose at each (rotation (T, 3, 3), position (T, 3): one pose
    repeated, or one per time) and the exposure, by default half the median frame interval
    (1 ms for a single frame)."""
    times = np.asarray(times, dtype=float)
    rotation = np.broadcast_to(poses.rotation, (times.size, 3, 3))
    position = np.broadcast_to(poses.position, (times.size, 3))
    exposure = 0.5 * np.median(np.diff(times)) if exposure is None and times.size > 1 else (exposure or 1e-3)
    return times, rotation, position, exposure


def light_margin(led_sigma_px: float, blur_px: float) -> int:
    """Past this many pixels from a vertex, the light is the background's: the spots' and the
    panel's antialiased edge's reach, widened by the blur."""
    return max(_spot_radius(led_sigma_px), 5) + _blur_radius(blur_px) + 1


def spot_amplitude(led_peak: float, led_sigma_px: float) -> float:
    """The integral of an LED's Gaussian spot whose peak is `led_peak`."""
    return led_peak * 2 * np.pi * led_sigma_px**2


def frames_at(
    rotation: np.ndarray,
    position: np.ndarray,
    region: tuple[int, ...],
    light: Callable[[int], tuple[Any, ...]],
    frame: Callable[..., np.ndarray],
    levels: np.ndarray,
) -> Iterator[np.ndarray]:
    """The (rows, cols) frames of `region`, one at a time: frame k is frame(region, *light(k),
    levels[k]), with light(k) computed again only when the pose changes (a static camera: once)."""
    last: tuple[bytes, bytes] | None = None
    lit: tuple[Any, ...] = ()
    for k in range(rotation.shape[0]):
        key = (rotation[k].tobytes(), position[k].tobytes())
        if key != last:
            last, lit = key, light(k)
        yield frame(region, *lit, levels[k])


@dataclass(frozen=True, eq=False)
class Rendering:
    """A capture as it is rendered: all but its frames, known before them, and the frames made
    one at a time, so that a writer holds none of them (`io.captures.write_rendering`).

    times (T,) s; camera, chip_rate, roi_origin, truth, luminaire: the `Capture`'s; frame_shape
    (rows, cols) and dtype of each frame; frames: an iterator of the T frames (once); key_frame:
    called after the last frame, gives the full key frame of a region-of-interest capture (None
    for full frames): it draws on the same random stream, after the frames."""

    times: np.ndarray
    camera: Camera
    chip_rate: float
    roi_origin: tuple[int, int] | None
    truth: Pose
    luminaire: Luminaire | None
    frame_shape: tuple[int, int]
    dtype: np.dtype
    frames: Iterator[np.ndarray]
    key_frame: Callable[[], np.ndarray | None]

    def collect(self, progress=None) -> Capture:
        """The `Capture` of every frame, in memory; progress: called as progress(done, total)."""
        frames = np.empty((self.times.size, *self.frame_shape), dtype=self.dtype)
        for k, image in enumerate(self.frames):
            frames[k] = image
            if progress:
                progress(k + 1, self.times.size)
        key = self.key_frame()
        return Capture(
            frames, self.times, self.camera, self.chip_rate, key, self.roi_origin, self.truth, self.luminaire
        )


def render_frames(
    camera: Camera,
    luminaire: Luminaire,
    poses: Pose,
    times,
    chips,
    chip_rate: float,
    *,
    mode: str = "leds",
    exposure: float | None = None,
    blur_px: float = 0.8,
    led_sigma_px: float = 1.2,
    led_peak: float = 0.8,
    panel_level: float = 0.55,
    background: float = 0.05,
    full_well: float = 4000.0,
    read_noise_dn: float = 2.0,
    bits: int = 8,
    occluder=None,
    roi=None,
    seed: int = 0,
) -> Rendering:
    """The `Rendering` of `luminaire` seen from `poses` (one, or one per time) at `times` (T,)
    seconds: its frames made as they are read (`render` collects them).

    mode: "leds" (four point LEDs) or "panel" (a bright quadrilateral with the P1 LED on its
    corner). Levels are fractions of full scale; full_well: electrons at full scale (photon
    noise); read_noise_dn: in output units; bits: 8 to 12. occluder: a polygon (K, 2) in pixels
    drawn in front at the background level. roi: (row0, row1, col0, col1): frames are that region
    and the capture carries a full key frame (the first pose, LED on) for the geometry.
    """
    if mode not in ("leds", "panel"):
        raise OptionError(f"mode must be 'leds' or 'panel', got {mode!r}")
    sensor = Sensor(bits, background, full_well, read_noise_dn)
    times, rotation, position, exposure = timeline(poses, times, exposure)
    rng = np.random.default_rng(seed)
    start = -rng.uniform(0.0, len(chips) / chip_rate)
    levels = on_fraction(np.asarray(chips, np.uint8), chip_rate, start, times, exposure)
    full = (0, camera.height, 0, camera.width)
    region = full if roi is None else tuple(int(v) for v in roi)
    margin = light_margin(led_sigma_px, blur_px)
    amplitude = spot_amplitude(led_peak, led_sigma_px)

    def light(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, steady, spot): the pixels that light of pose k reaches, blurred and
        occluded; steady includes the background, spot is the P1 LED fully on."""
        pose = Pose(np.array(rotation[k]), np.array(position[k]))
        vertices_camera = pose.world_to_camera(luminaire.vertices_world)
        pixels = camera.project(vertices_camera)
        box = _patch(pixels, margin, camera)
        shape = (box[1] - box[0], box[3] - box[2])
        steady = np.full(shape, background)
        spot = np.zeros(shape)
        if shape[0] and shape[1]:
            if mode == "panel":
                ideal = np.stack(
                    (
                        camera.fx * vertices_camera[:, 0] / vertices_camera[:, 2] + camera.cx,
                        camera.fy * vertices_camera[:, 1] / vertices_camera[:, 2] + camera.cy,
                    ),
                    axis=-1,
                )
                steady += panel_level * _panel(camera, ideal, box)
            else:
                for i in (1, 2, 3):
                    _add_spot(steady, pixels[i, 0], pixels[i, 1], led_sigma_px, amplitude, box[0], box[2])
            _add_spot(spot, pixels[0, 0], pixels[0, 1], led_sigma_px, amplitude, box[0], box[2])
            steady, spot = _blur(steady, blur_px), _blur(spot, blur_px)
            hidden = _occluded(occluder, box)
            if hidden is not None:
                steady[hidden], spot[hidden] = background, 0.0
        reached = (np.abs(steady - background) > _DARK) | (spot > _DARK)
        rows, cols = np.nonzero(reached)
        return rows + box[0], cols + box[2], steady[reached], spot[reached]

    def frame(area, rows, cols, steady, spot, level):
        out = sensor.background_frame(area, rng)
        inside = (rows >= area[0]) & (rows < area[1]) & (cols >= area[2]) & (cols < area[3])
        out[rows[inside] - area[0], cols[inside] - area[2]] = sensor.expose(steady[inside] + level * spot[inside], rng)
        return out

    return Rendering(
        times,
        camera,
        chip_rate,
        None if roi is None else (region[0], region[2]),
        Pose(np.array(rotation), np.array(position)),
        luminaire,
        (region[1] - region[0], region[3] - region[2]),
        np.dtype(sensor.dtype),
        frames_at(rotation, position, region, light, frame, levels),
        (lambda: None) if roi is None else (lambda: frame(full, *light(0), 1.0)),
    )


def render(
    camera: Camera, luminaire: Luminaire, poses: Pose, times, chips, chip_rate: float, *, progress=None, **options
):
    """Frames of `luminaire` seen from `poses` (one, or one per time) at `times` (T,) seconds, as
    one `Capture` in memory; the options are `render_frames`'s (mode, exposure, blur_px,
    led_sigma_px, led_peak, panel_level, background, full_well, read_noise_dn, bits, occluder,
    roi, seed). progress: called as progress(done, total) as frames are made."""
    return render_frames(camera, luminaire, poses, times, chips, chip_rate, **options).collect(progress)
