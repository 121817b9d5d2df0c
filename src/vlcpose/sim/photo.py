"""Synthetic rolling-shutter photos of tone beacons: banded LED blobs in a dark room.

Light model, in the sensor's frame (rows read one after another, `Camera.row_time` apart), as
the real photos of docs/photos.md show an LED ("What a real LED looks like"): each beacon is a
disc of the apparent radius of an LED `led_diameter` across at its depth, defocused by a
Gaussian of `blur_px`, in a glow (the lens's scatter of a bright source) that falls from
`glow` of the disc's level at its edge by e every `glow_px` pixels. Row r is exposed over
[t0 + r row_time, t0 + r row_time + exposure], so all of a beacon's light that reaches row r,
core and glow alike, is scaled by the fraction of that interval its 50 %-duty square wave is
on (and `off_level` of its light while off): bands 1 / (f row_time) rows apart across the whole
blob, dimmer with the glow the further out. Then photon noise (Gaussian with the Poisson
variance), read noise, saturation (clipping at full scale), quantisation to 8 bits, hot pixels,
an optional colour tint and JPEG compression (4:2:0 for colour, as a phone's). Other lamps are
the same discs without modulation.

The defaults are the Luxapose rig's LEDs as the Lumia 1020 saw them from 2.4 m
(`benchmarks/photo_profiles.py` prints the real and rendered profiles side by side): a core
saturated some 25-30 px across (a 9.5 mm disc at 20 times full scale) in a glow of 0.9 times
full scale at its edge falling by e every 15 px (the real ones: 12-20), 120-160 px across above
the noise, and dark pixels
that vary by under a DN (read_noise_dn 0.8: the phone's own noise reduction smooths the rest). A frosted bulb
(the chandelier's) is a wider disc below full scale with a faint glow: led_diameter 0.1,
led_level 0.6, glow 0.05, glow_px 6.

Speed (as sim/render.py): the light is the background's alone outside the sources' boxes, so
only those are modelled pixel by pixel; every other pixel is drawn from the background's
quantised distribution through a table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import as_float_array, finite, positive_scalar
from ..errors import OptionError, ShapeError
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..model.site import Site
from .render import _TABLE_BITS, _blur, _blur_radius, background_table
from .scenes import Scenes, _perpendicular_turn, look_at, random_scenes

_SCALE = 255
# Light below this (a thousandth of a DN) is no light: the pixel is the background's.
_DARK = 1e-6
# The glow is cut where it falls below a ten-thousandth of its level at the disc's edge.
_GLOW_REACH = 9.2

# The public Luxapose rig (Kuo et al., MobiCom 2014) as issue 26 gives it.
_LUXAPOSE_HEIGHT = 2.46
_LUXAPOSE_RECTANGLE = (0.7112, 0.7366)
_LUXAPOSE_TONES = (2000.0, 2500.0, 3000.0, 3500.0, 4000.0)
# The rig's centre: that of sim.scenes' 5 m x 5 m room, so that its poses reach any tilt.
_LUXAPOSE_CENTRE = (2.5, 2.5)


@dataclass(frozen=True, eq=False)
class PhotoTruth:
    """What a rendered photo shows, in the returned image's pixels.

    pixels: (B, 2) float, each beacon's true image centre (the projection of its position; NaN
        behind the camera). in_view: (B,) bool, the centre in front of the camera and inside
        the image. radius_px: (B,) float, each beacon's disc radius in pixels. lamp_pixels:
        (L, 2) float, the other lamps' centres. start_time: s, t0 of row 0's exposure;
        phases: (B,) in [0, 1), each square wave's phase in cycles at t = 0.
    """

    pixels: np.ndarray
    in_view: np.ndarray
    radius_px: np.ndarray
    lamp_pixels: np.ndarray
    start_time: float
    phases: np.ndarray


@dataclass(frozen=True, eq=False)
class Photo:
    """image: (H, W) or (H, W, 3) uint8 (colour in OpenCV's BGR order); camera: the camera of
    `image` (for a portrait photo, `portrait_camera` of the sensor's); truth: PhotoTruth."""

    image: np.ndarray
    camera: Camera
    truth: PhotoTruth


def luxapose_rig() -> tuple[Site, Camera]:
    """The Luxapose rig and phone: five beacons at 2.46 m, the corners of a 0.7112 x 0.7366 m
    rectangle (x along the 0.7112 m side) centred at (2.5, 2.5) and its centre, and the Nokia
    Lumia 1020's back camera (7712 x 4352 px, f = 5620 px, principal point at the image centre,
    row_time 1/47,540 s).

    The tones' placement is not published: 2000, 2500, 3000, 3500 Hz go round the corners from
    the one nearest the origin (Luminaire.rectangle's P1..P4) and 4000 Hz is the centre's.
    """
    corners = _rig_rectangle().vertices_world
    positions = np.vstack((corners, corners.mean(axis=0)))
    camera = Camera(5620.0, 5620.0, (7712 - 1) / 2, (4352 - 1) / 2, 7712, 4352, row_time=1 / 47_540)
    return Site((), _LUXAPOSE_TONES, positions), camera


def rig_scenes(
    n: int,
    camera: Camera,
    *,
    distance: tuple[float, float] = (1.0, 4.0),
    max_tilt_deg: float = 30.0,
    seed: int = 0,
    margin_px: float = 80.0,
) -> Scenes:
    """`n` seeded poses of `camera` below the Luxapose rig that see all five beacons at least
    `margin_px` inside the image (`sim.random_scenes`: the camera beneath the rectangle,
    `distance` (low, high) m below its plane, seeing it within `max_tilt_deg` of straight up and
    aimed at it within a third of that). Scenes.luminaire is the rectangle of the four corners."""
    heights = (_LUXAPOSE_HEIGHT - distance[1], _LUXAPOSE_HEIGHT - distance[0])
    return random_scenes(
        n,
        camera,
        _rig_rectangle(),
        seed=seed,
        height_range=heights,
        aim_offset_deg=max_tilt_deg / 3,
        margin_px=margin_px,
        max_view_deg=max_tilt_deg,
    )


def beacon_scenes(
    n: int,
    camera: Camera,
    site: Site,
    *,
    distance: tuple[float, float] = (1.0, 4.0),
    max_tilt_deg: float = 30.0,
    seed: int = 0,
    margin_px: float = 80.0,
) -> Pose:
    """`n` seeded poses of `camera` below any site's beacons (on a ceiling, seen from below) that
    see all of them at least `margin_px` inside the image: the camera `distance` (low, high) m
    below their centre's height, placed so that it sees their centre within `max_tilt_deg` of
    straight up, aimed at it within a third of that, with any roll. A batch `Pose`."""
    if not isinstance(site, Site) or site.beacon_frequencies.size == 0:
        raise OptionError("site must be a vlcpose.Site with at least one beacon")
    if not (0 < distance[0] <= distance[1]) or not 0 <= max_tilt_deg < 90:
        raise OptionError(
            f"distance must be 0 < low <= high m and max_tilt_deg in [0, 90), got {distance}, {max_tilt_deg}"
        )
    rng = np.random.default_rng(seed)
    centre = site.beacon_positions.mean(axis=0)
    rotations: list[np.ndarray] = []
    positions: list[np.ndarray] = []
    draws = 0
    while sum(len(p) for p in positions) < n:
        m = max(64, 2 * n)
        draws += m
        if draws > 1000 * n + 100_000:
            raise OptionError("no camera pose in the given ranges sees all the beacons; widen them or lower margin_px")
        below = rng.uniform(*distance, m)
        # The sight line's angle from the vertical, uniform over the cap's solid angle.
        tilt = np.arccos(1 - rng.uniform(0, 1, m) * (1 - np.cos(np.radians(max_tilt_deg))))
        azimuth = rng.uniform(-np.pi, np.pi, m)
        position = centre + np.column_stack(
            (below * np.tan(tilt) * np.cos(azimuth), below * np.tan(tilt) * np.sin(azimuth), -below)
        )
        aim = (centre - position) / np.linalg.norm(centre - position, axis=-1, keepdims=True)
        axis = _perpendicular_turn(
            aim, np.radians(max_tilt_deg / 3) * rng.uniform(0, 1, m), rng.uniform(-np.pi, np.pi, m)
        )
        rotation = look_at(position, position + axis, rng.uniform(-np.pi, np.pi, m))
        beacons = Pose(rotation, position).world_to_camera(
            np.broadcast_to(site.beacon_positions, (m,) + site.beacon_positions.shape)
        )
        pixels = camera.project(beacons)
        inside = (
            np.all(beacons[..., 2] > 0, axis=1)
            & np.all((pixels[..., 0] >= margin_px) & (pixels[..., 0] <= camera.width - 1 - margin_px), axis=1)
            & np.all((pixels[..., 1] >= margin_px) & (pixels[..., 1] <= camera.height - 1 - margin_px), axis=1)
        )
        keep = np.flatnonzero(inside)
        rotations.append(rotation[keep])
        positions.append(position[keep])
    return Pose(np.concatenate(rotations)[:n], np.concatenate(positions)[:n])


def _rig_rectangle() -> Luminaire:
    return Luminaire.rectangle(*_LUXAPOSE_RECTANGLE, (*_LUXAPOSE_CENTRE, _LUXAPOSE_HEIGHT))


def portrait_camera(camera: Camera) -> Camera:
    """The camera of a photo turned to portrait: `camera.turned(1)`, the sensor's image rotated
    90 degrees clockwise, so that sensor pixel (u, v) is portrait pixel (height - 1 - v, u) and
    sensor rows are portrait columns, read from right to left."""
    return camera.turned(1)


def on_fraction(frequency: float, phase: float, starts: np.ndarray, exposure: float) -> np.ndarray:
    """The fraction of [starts, starts + exposure] (s) that a 50 %-duty square wave of
    `frequency` Hz is on; it is on while frac(frequency t + phase) < 1/2. starts: (R,) s."""

    def on_time(t):
        # Integral of the square wave from the cycle count 0 to t, in cycles.
        cycles = frequency * t + phase
        return 0.5 * np.floor(cycles) + np.minimum(cycles - np.floor(cycles), 0.5)

    return (on_time(starts + exposure) - on_time(starts)) / (frequency * exposure)


def _disc_light(shape, u, v, radius, level, blur_px, glow, glow_px):
    """(rows, cols) float32 light of a disc centred at window pixel (u, v): antialiased by its
    centre distance, blurred, in a glow of `glow * level` at its edge falling by e every
    `glow_px` pixels outward (its level inside the disc)."""
    rows, cols = np.ogrid[: shape[0], : shape[1]]
    distance = np.sqrt((cols - u) ** 2 + (rows - v) ** 2)
    disc = level * np.clip(radius - distance + 0.5, 0.0, 1.0).astype(np.float32)
    light = _blur(disc, blur_px)
    if glow > 0:
        light += (glow * level * np.exp(-np.maximum(distance - radius, 0.0) / glow_px)).astype(np.float32)
    return light


def _source_light(camera, centre, radius, level, row_scale, blur_px, glow, glow_px):
    """(rows, cols, light) of the pixels one source reaches; row_scale(rows) (n,) scales each
    sensor row (its modulation), or None for a steady lamp."""
    reach = radius + 1 + _blur_radius(blur_px) + (_GLOW_REACH * glow_px if glow > 0 else 0.0)
    r0, c0 = int(math.floor(centre[1] - reach)), int(math.floor(centre[0] - reach))
    r1, c1 = int(math.ceil(centre[1] + reach)) + 1, int(math.ceil(centre[0] + reach)) + 1
    # The window may stick out of the sensor: the light is made whole, then cut.
    light = _disc_light((r1 - r0, c1 - c0), centre[0] - c0, centre[1] - r0, radius, level, blur_px, glow, glow_px)
    if row_scale is not None:
        light *= row_scale(np.arange(r0, r1))[:, None].astype(np.float32)
    rr0, rr1, cc0, cc1 = max(r0, 0), min(r1, camera.height), max(c0, 0), min(c1, camera.width)
    if rr0 >= rr1 or cc0 >= cc1:
        return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0, np.float32)
    light = light[rr0 - r0 : rr1 - r0, cc0 - c0 : cc1 - c0]
    rows, cols = np.nonzero(light > _DARK)
    return rows + rr0, cols + cc0, light[rows, cols]


def render_photo(
    camera: Camera,
    site: Site,
    pose: Pose,
    *,
    exposure: float = 1 / 16_000,
    led_diameter: float = 0.0095,
    led_level: float = 20.0,
    blur_px: float = 1.5,
    glow: float = 0.045,
    glow_px: float = 15.0,
    off_level: float = 0.001,
    background: float = 0.004,
    full_well: float = 4000.0,
    read_noise_dn: float = 0.8,
    hot_pixels: int = 0,
    other_lamps=None,
    lamp_diameter: float = 0.03,
    colour: bool = False,
    jpeg_quality: int | None = None,
    portrait: bool = False,
    seed: int = 0,
) -> Photo:
    """A rolling-shutter photo of `site`'s beacons from `pose` (module docstring: the model).

    camera: the sensor's camera (landscape; rows in readout order), `camera.row_time` > 0.
    exposure: s. led_diameter, lamp_diameter: m. Levels are fractions of full scale: led_level is
    a beacon's core while on for the whole exposure (above 1: a saturated core), background the
    dark room's. blur_px: the defocus Gaussian's sigma; glow: the glow's level at the disc's
    edge over the core's; glow_px: pixels over which it falls by e; off_level: the share of its
    light an LED gives while off (the real rig's dark bands through its core read 0.1-0.2 % of
    its light). full_well: electrons at full scale (photon noise); read_noise_dn: in DN.
    hot_pixels: how many pixels read full scale.
    other_lamps: (L, 3) world metres, steady lamps (not beacons). colour: (H, W, 3) BGR with a
    warm-white tint. jpeg_quality: None (no compression) or 1-100. portrait: the image turned 90
    degrees clockwise (`portrait_camera`). seed: the noise, t0 and the beacons' phases.
    """
    if not isinstance(camera, Camera):
        raise OptionError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    if not camera.row_time > 0:
        raise OptionError(f"camera: row_time must be positive for a rolling-shutter photo, got {camera.row_time}")
    if not isinstance(site, Site) or site.beacon_frequencies.size == 0:
        raise OptionError("site must be a vlcpose.Site with at least one beacon")
    if not isinstance(pose, Pose) or pose.is_batch:
        raise OptionError("pose must be one vlcpose.Pose (not a batch)")
    exposure, led_diameter, lamp_diameter = (
        positive_scalar(v, n)
        for v, n in ((exposure, "exposure"), (led_diameter, "led_diameter"), (lamp_diameter, "lamp_diameter"))
    )
    led_level, full_well = positive_scalar(led_level, "led_level"), positive_scalar(full_well, "full_well")
    glow_px = positive_scalar(glow_px, "glow_px")
    for value, name in (
        (blur_px, "blur_px"),
        (glow, "glow"),
        (background, "background"),
        (read_noise_dn, "read_noise_dn"),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise OptionError(f"{name} must be a finite number >= 0, got {value!r}")
    if not (math.isfinite(off_level) and 0 <= off_level < 1):
        raise OptionError(f"off_level must be a number in [0, 1), got {off_level!r}")
    if jpeg_quality is not None and not (isinstance(jpeg_quality, int) and 1 <= jpeg_quality <= 100):
        raise OptionError(f"jpeg_quality must be None or a whole number from 1 to 100, got {jpeg_quality!r}")
    if not (isinstance(hot_pixels, int) and hot_pixels >= 0):
        raise OptionError(f"hot_pixels must be a whole number >= 0, got {hot_pixels!r}")
    lamps = (
        np.empty((0, 3)) if other_lamps is None else finite(as_float_array(other_lamps, "other_lamps"), "other_lamps")
    )
    if lamps.ndim != 2 or lamps.shape[1] != 3:
        raise ShapeError(f"other_lamps must have shape (L, 3), got {lamps.shape}")
    image_camera = portrait_camera(camera) if portrait else camera

    rng = np.random.default_rng(seed)
    start_time = float(rng.uniform(0.0, 1.0))
    phases = rng.uniform(0.0, 1.0, site.beacon_frequencies.size)
    beacons_camera = pose.world_to_camera(site.beacon_positions)
    lamps_camera = pose.world_to_camera(lamps)
    beacon_pixels, lamp_pixels = camera.project(beacons_camera), camera.project(lamps_camera)
    radius = 0.5 * led_diameter * camera.fx / beacons_camera[:, 2]

    pieces = []
    for k, frequency in enumerate(site.beacon_frequencies):
        if not np.isfinite(beacon_pixels[k]).all():
            continue

        def modulation(rows, frequency=frequency, phase=phases[k]):
            on = on_fraction(frequency, phase, start_time + rows * camera.row_time, exposure)
            return off_level + (1.0 - off_level) * on

        pieces.append(_source_light(camera, beacon_pixels[k], radius[k], led_level, modulation, blur_px, glow, glow_px))
    for k in range(lamps.shape[0]):
        if np.isfinite(lamp_pixels[k]).all():
            lamp_radius = 0.5 * lamp_diameter * camera.fx / lamps_camera[k, 2]
            pieces.append(_source_light(camera, lamp_pixels[k], lamp_radius, led_level, None, blur_px, glow, glow_px))

    table = background_table(background, full_well, read_noise_dn, 8)
    image = table[rng.integers(0, 1 << _TABLE_BITS, (camera.height, camera.width), dtype=np.uint16)]
    if pieces:
        # Overlapping sources add: their pixels are summed by flat index before exposure.
        index = np.concatenate([r * camera.width + c for r, c, _ in pieces])
        light = np.concatenate([value for _, _, value in pieces])
        index, where = np.unique(index, return_inverse=True)
        light = np.bincount(where, weights=light).astype(np.float32) + np.float32(background)
        sigma = np.sqrt(light / np.float32(full_well) + np.float32((read_noise_dn / _SCALE) ** 2))
        exposed = (light + sigma * rng.standard_normal(light.shape, dtype=np.float32)) * _SCALE
        image.reshape(-1)[index] = np.clip(np.rint(exposed), 0, _SCALE).astype(np.uint8)
    if hot_pixels:
        image.reshape(-1)[rng.integers(0, image.size, hot_pixels)] = _SCALE
    if portrait:
        image = np.ascontiguousarray(np.rot90(image, -1))
        beacon_pixels = np.stack((camera.height - 1 - beacon_pixels[:, 1], beacon_pixels[:, 0]), axis=-1)
        lamp_pixels = np.stack((camera.height - 1 - lamp_pixels[:, 1], lamp_pixels[:, 0]), axis=-1)
    if colour:
        # Warm white: the blue channel a little weaker, as a phosphor LED's through a Bayer filter.
        image = np.stack([np.rint(image * gain).astype(np.uint8) for gain in (0.85, 1.0, 1.0)], axis=-1)
    if jpeg_quality is not None:
        import cv2

        _, encoded = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        image = cv2.imdecode(encoded, cv2.IMREAD_UNCHANGED)
    in_view = (
        np.isfinite(beacon_pixels).all(axis=1)
        & (beacon_pixels[:, 0] >= -0.5)
        & (beacon_pixels[:, 0] <= image_camera.width - 0.5)
        & (beacon_pixels[:, 1] >= -0.5)
        & (beacon_pixels[:, 1] <= image_camera.height - 0.5)
    )
    truth = PhotoTruth(beacon_pixels, in_view, radius, lamp_pixels, start_time, phases)
    return Photo(image, image_camera, truth)
