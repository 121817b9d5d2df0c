"""Synthetic camera frames of a site: every luminaire in view, each with its own VLC stream.

The light model is `sim.render`'s (antialiased panels, a Gaussian spot for the transmitting LED
at P1, defocus blur, photon and read noise, quantisation), reused piece by piece. A luminaire
the site gives the kind "leds" is drawn as `sim.render`'s mode "leds" draws one: four point LEDs
(Gaussian spots) at its vertices, three steady and the one at P1 the transmitter. What a site
adds: each luminaire's transmitter sends `vlc.encode(luminaire, id)` from a phase of its own
(uniform over its cycle) at a rate of its own (the nominal chip rate off by a clock error
uniform in +-`clock_error`), so the streams overlap in time with no common timing; luminaires
that reach past the image border are cut by it; a luminaire with a vertex behind the camera is
not drawn (on a ceiling that is one behind the viewer's back).

Speed: as in `sim.render`, only the pixels some light reaches are exposed one by one; the steady
light of all luminaires is summed once per pose, and a frame adds each transmitter's spot scaled
by its level. Every other pixel is drawn from the background's table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OptionError
from ..model.camera import Camera
from ..model.capture import Capture
from ..model.pose import Pose
from ..model.site import LEDS, Site
from ..vlc import FRAME_CHIPS, encode
from ..vlc.channel import on_fraction
from .render import (
    _DARK,
    Rendering,
    Sensor,
    _add_spot,
    _blur,
    _panel,
    _patch,
    frames_at,
    light_margin,
    spot_amplitude,
    timeline,
)

# The nearest a vertex may be to the camera's plane (metres of depth) for its luminaire to be drawn.
_MIN_DEPTH = 0.05


@dataclass(frozen=True, eq=False)
class SiteCapture:
    """A rendered capture of a site and what the renderer knew of its transmitters.

    capture: the frames (`Capture`, with `truth` the pose per frame); ids (L,): the site's
    luminaire ids in its order; rates (L,) chips/s each transmitter ran at; starts (L,) s: the
    time one of its frames began (its cycle repeats every FRAME_CHIPS / rate)."""

    capture: Capture
    site: Site
    ids: np.ndarray
    rates: np.ndarray
    starts: np.ndarray

    def truth_dict(self) -> dict:
        """The transmitters' truth as JSON values (the render's sidecar)."""
        return {
            "ids": self.ids.tolist(),
            "rates": self.rates.tolist(),
            "starts": self.starts.tolist(),
            "site": self.site.to_dict(),
        }

    def frame_starts(self, index: int, until: float) -> np.ndarray:
        """The times transmitter `index` began a frame, from its phase up to `until` seconds."""
        period = FRAME_CHIPS / self.rates[index]
        first = self.starts[index] + np.ceil((self.capture.times[0] - self.starts[index]) / period) * period
        return np.arange(first, until, period)


@dataclass(frozen=True, eq=False)
class SiteRendering:
    """A capture of a site as it is rendered (`Rendering`: frames made one at a time) and its
    transmitters' truth (as `SiteCapture`'s)."""

    rendering: Rendering
    site: Site
    ids: np.ndarray
    rates: np.ndarray
    starts: np.ndarray

    def collect(self, progress=None) -> SiteCapture:
        """The `SiteCapture` of every frame, in memory; progress as `Rendering.collect`'s."""
        return SiteCapture(self.rendering.collect(progress), self.site, self.ids, self.rates, self.starts)


def transmitter_band(camera: Camera, site: Site, pose: Pose, rows: int = 60) -> tuple[int, int, int, int]:
    """(row0, row1, 0, width): the band of rows holding every transmitter (P1) in view from
    `pose`, widened to at least `rows`: a region of interest for `render_site`'s roi."""
    rows_seen = []
    for luminaire in site.luminaires.values():
        p = pose.world_to_camera(luminaire.vertices_world[:1])
        if p[0, 2] > _MIN_DEPTH:
            u, v = camera.project(p)[0]
            if 0 <= u < camera.width and 0 <= v < camera.height:
                rows_seen.append(v)
    if not rows_seen:
        raise OptionError("no transmitter is in view from this pose: no band of rows to read")
    low, high = int(np.floor(min(rows_seen))) - rows // 2, int(np.ceil(max(rows_seen))) + rows // 2
    low, high = max(low, 0), min(high, camera.height)
    return low, high, 0, camera.width


def render_site_frames(
    camera: Camera,
    site: Site,
    poses: Pose,
    times,
    chip_rate: float,
    *,
    clock_error: float = 0.02,
    exposure: float | None = None,
    blur_px: float = 0.8,
    led_sigma_px: float = 1.2,
    led_peak: float = 0.8,
    panel_level: float = 0.55,
    background: float = 0.05,
    full_well: float = 4000.0,
    read_noise_dn: float = 2.0,
    bits: int = 8,
    roi=None,
    seed: int = 0,
    rates=None,
    starts=None,
) -> SiteRendering:
    """The frames, made as they are read (`render_site` collects them), of every luminaire of
    `site` (panels, and four-LED arrays: `Site.kinds`) seen from `poses` (one, or one per time)
    at `times` (T,).

    clock_error: each transmitter's rate is chip_rate (1 + e), e uniform in +-clock_error (its
    own draw); rates, starts: (L,) to set the transmitters' rates and frame start times instead.
    roi: (row0, row1, col0, col1): frames are that region, with a full key frame (the first
    pose, every transmitter on) for the geometry (`transmitter_band` gives one). Levels and noise
    as `sim.render.render`.
    """
    if not isinstance(site, Site) or not site.luminaires:
        raise OptionError("site must be a vlcpose.Site holding at least one luminaire")
    sensor = Sensor(bits, background, full_well, read_noise_dn)
    if not 0 <= clock_error < 0.5:
        raise OptionError(f"clock_error must be in [0, 0.5), got {clock_error}")
    times, rotation, position, exposure = timeline(poses, times, exposure)
    rng = np.random.default_rng(seed)
    ids = np.array(list(site.luminaires), dtype=np.int64)
    luminaires = [site.luminaires[i] for i in ids]
    arrays = [site.kinds[i] == LEDS for i in ids]
    if rates is None:
        rates = chip_rate * (1.0 + rng.uniform(-clock_error, clock_error, ids.size))
    if starts is None:
        starts = -rng.uniform(0.0, FRAME_CHIPS / np.asarray(rates))
    rates, starts = np.asarray(rates, float).reshape(ids.size), np.asarray(starts, float).reshape(ids.size)
    levels = np.stack(
        [
            on_fraction(encode(lum, int(i)), rate, start, times, exposure)
            for lum, i, rate, start in zip(luminaires, ids, rates, starts)
        ]
    )
    full = (0, camera.height, 0, camera.width)
    region = full if roi is None else tuple(int(v) for v in roi)
    margin = light_margin(led_sigma_px, blur_px)
    amplitude = spot_amplitude(led_peak, led_sigma_px)

    def light(k: int) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray] | None]]:
        """(flat (P,), steady (P,), spots [(positions, values)] per luminaire): the pixels that
        light of pose k reaches, as flat full-frame indices, the steady light above the
        background there, and each transmitter's spot fully on."""
        pose = Pose(np.array(rotation[k]), np.array(position[k]))
        flats: list[np.ndarray] = []
        steadies: list[np.ndarray] = []
        spot_parts: list[tuple[np.ndarray, np.ndarray] | None] = []
        for lum, leds in zip(luminaires, arrays):
            vertices = pose.world_to_camera(lum.vertices_world)
            if np.any(vertices[:, 2] <= _MIN_DEPTH):
                spot_parts.append(None)
                continue
            pixels = camera.project(vertices)
            box = _patch(pixels, margin, camera)
            shape = (box[1] - box[0], box[3] - box[2])
            if not (shape[0] and shape[1]):
                spot_parts.append(None)
                continue
            ideal = np.stack(
                (
                    camera.fx * vertices[:, 0] / vertices[:, 2] + camera.cx,
                    camera.fy * vertices[:, 1] / vertices[:, 2] + camera.cy,
                ),
                axis=-1,
            )
            if leds:
                # An array's steady light is its three other LEDs; between them the ceiling is dark.
                steady = np.zeros(shape)
                for i in (1, 2, 3):
                    _add_spot(steady, pixels[i, 0], pixels[i, 1], led_sigma_px, amplitude, box[0], box[2])
                steady = _blur(steady, blur_px)
            else:
                steady = _blur(panel_level * _panel(camera, ideal, box), blur_px)
            spot = np.zeros(shape)
            _add_spot(spot, pixels[0, 0], pixels[0, 1], led_sigma_px, amplitude, box[0], box[2])
            spot = _blur(spot, blur_px)
            rows, cols = np.nonzero((steady > _DARK) | (spot > _DARK))
            flat = (rows + box[0]) * camera.width + cols + box[2]
            flats.append(flat)
            steadies.append(steady[rows, cols])
            lit = spot[rows, cols] > _DARK
            spot_parts.append((flat[lit], spot[rows, cols][lit]))
        if not flats:
            return np.empty(0, np.int64), np.empty(0), spot_parts
        flat = np.concatenate(flats)
        unique, inverse = np.unique(flat, return_inverse=True)
        # Neighbouring panels' blurred margins may share pixels: their light adds.
        steady = np.bincount(inverse, weights=np.concatenate(steadies), minlength=unique.size)
        spots = [None if part is None else (np.searchsorted(unique, part[0]), part[1]) for part in spot_parts]
        return unique, steady, spots

    def frame(area, flat, steady, spots, level):
        width = area[3] - area[2]
        out = sensor.background_frame(area, rng)
        lit = background + steady
        for k, spot in enumerate(spots):
            if spot is not None:
                lit[spot[0]] += level[k] * spot[1]
        rows, cols = np.divmod(flat, camera.width)
        inside = (rows >= area[0]) & (rows < area[1]) & (cols >= area[2]) & (cols < area[3])
        if inside.all():
            out.reshape(-1)[(rows - area[0]) * width + cols - area[2]] = sensor.expose(lit, rng)
        else:
            out[rows[inside] - area[0], cols[inside] - area[2]] = sensor.expose(lit[inside], rng)
        return out

    rendering = Rendering(
        times,
        camera,
        chip_rate,
        None if roi is None else (region[0], region[2]),
        Pose(np.array(rotation), np.array(position)),
        None,
        (region[1] - region[0], region[3] - region[2]),
        np.dtype(sensor.dtype),
        frames_at(rotation, position, region, light, frame, levels.T),
        (lambda: None) if roi is None else (lambda: frame(full, *light(0), np.ones(ids.size))),
    )
    return SiteRendering(rendering, site, ids, rates, starts)


def render_site(camera: Camera, site: Site, poses: Pose, times, chip_rate: float, *, progress=None, **options):
    """Frames of every luminaire of `site` seen from `poses` at `times` (T,), as one `SiteCapture`
    in memory; the options are `render_site_frames`'s (clock_error, exposure, blur_px,
    led_sigma_px, led_peak, panel_level, background, full_well, read_noise_dn, bits, roi, seed,
    rates, starts). progress: called as progress(done, total) as frames are made."""
    return render_site_frames(camera, site, poses, times, chip_rate, **options).collect(progress)
