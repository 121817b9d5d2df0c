"""Seeded scenes of a ceiling of luminaires: a grid site, and cameras below it looking up.

The receiver rule (the issue's): position uniform over the room's floor plan at a height
uniform in `height_range`; the optical axis turned from straight up by an angle uniform in
[0, `tilt_deg`] towards a uniform direction; roll uniform in (-pi, pi]. A luminaire is in view
when its four corners are in front of the camera and at least `margin_px` inside the image.
`ceiling_scenes(..., in_view=k)` keeps the draws that see exactly k luminaires, so that the
accuracy with k luminaires is measured on scenes of k (a draw that sees another luminaire only
in part is kept: its corners are simply not used). The same seed gives the same scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OptionError
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..model.site import Site
from .scenes import _perpendicular_turn, look_at, table3_camera

ROOM = (5.0, 5.0, 3.0)


def grid_site(
    rows: int = 3,
    columns: int = 3,
    size: float = 0.6,
    spacing: float = 1.2,
    height: float = 3.0,
    centre=(ROOM[0] / 2, ROOM[1] / 2),
    first_id: int = 1,
) -> Site:
    """A site of `rows` x `columns` square panels `size` metres wide, `spacing` apart centre to
    centre, level at `height`, centred on `centre` (x, y); ids from `first_id`, row by row along
    X then Y. Each panel's vertices are `Luminaire.rectangle`'s order (P1 at its -X -Y corner)."""
    if rows < 1 or columns < 1:
        raise OptionError(f"rows and columns must be at least 1, got {rows} and {columns}")
    if not spacing > size > 0:
        raise OptionError(f"the panels must not touch: spacing ({spacing:g}) must exceed size ({size:g}) > 0")
    luminaires = []
    for j in range(rows):
        for i in range(columns):
            x = centre[0] + (i - (columns - 1) / 2) * spacing
            y = centre[1] + (j - (rows - 1) / 2) * spacing
            luminaires.append((first_id + j * columns + i, Luminaire.rectangle(size, size, (x, y, height))))
    return Site(luminaires)


def site_corners(site: Site) -> tuple[np.ndarray, np.ndarray]:
    """(ids (L,), corners (4 L, 3)): every luminaire's P1..P4 in the site's order."""
    ids = np.array(list(site.luminaires), dtype=np.int64)
    corners = np.concatenate([site.luminaires[i].vertices_world for i in ids]) if ids.size else np.empty((0, 3))
    return ids, corners


def luminaires_in_view(camera: Camera, site: Site, pose: Pose, margin_px: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """(in_view (N, L) bools, pixels (N, 4 L, 2)): which luminaires each pose sees whole, and
    the pixels of every corner (NaN behind the camera)."""
    _, corners = site_corners(site)
    rotation, position = pose.rotation.reshape(-1, 3, 3), pose.position.reshape(-1, 3)
    camera_points = np.einsum("nji,nkj->nki", rotation, corners[None] - position[:, None, :])
    front = camera_points[..., 2] > 1e-6
    safe = np.where(front[..., None], camera_points, (0.0, 0.0, 1.0))
    pixels = np.where(front[..., None], camera.project(safe), np.nan)
    inside = (
        front
        & (pixels[..., 0] >= margin_px)
        & (pixels[..., 0] <= camera.width - 1 - margin_px)
        & (pixels[..., 1] >= margin_px)
        & (pixels[..., 1] <= camera.height - 1 - margin_px)
    )
    return inside.reshape(inside.shape[0], -1, 4).all(axis=-1), pixels


def upward_poses(
    rng: np.random.Generator,
    n: int,
    room: tuple[float, float, float] = ROOM,
    height_range: tuple[float, float] = (0.5, 1.5),
    tilt_deg: float = 20.0,
) -> Pose:
    """`n` cameras drawn by the module's rule (position, tilt from straight up, roll)."""
    position = np.column_stack((rng.uniform(0, room[0], n), rng.uniform(0, room[1], n), rng.uniform(*height_range, n)))
    up = np.broadcast_to((0.0, 0.0, 1.0), (n, 3))
    axis = _perpendicular_turn(up, np.radians(tilt_deg) * rng.uniform(0, 1, n), rng.uniform(-np.pi, np.pi, n))
    return Pose(look_at(position, position + axis, rng.uniform(-np.pi, np.pi, n)), position)


@dataclass(frozen=True, eq=False)
class CeilingScenes:
    """N scenes of a site: true poses, the luminaires each sees whole (N, L) and the noise-free
    pixels of every corner (N, 4 L, 2), NaN for the corners of the luminaires not in view."""

    camera: Camera
    site: Site
    poses: Pose
    in_view: np.ndarray
    pixels: np.ndarray
    seed: int

    def __len__(self) -> int:
        return self.pixels.shape[0]

    @property
    def world(self) -> np.ndarray:
        """(4 L, 3): every corner of the site, the rows of `pixels`."""
        return site_corners(self.site)[1]


def ceiling_scenes(
    n: int,
    site: Site | None = None,
    camera: Camera | None = None,
    in_view: int | None = None,
    seed: int = 0,
    room: tuple[float, float, float] = ROOM,
    height_range: tuple[float, float] = (0.5, 1.5),
    tilt_deg: float = 20.0,
    margin_px: float = 5.0,
) -> CeilingScenes:
    """`n` scenes of `site` (default `grid_site()`) seen by `camera` (default Table III's) by
    the module's rule; in_view: keep only those that see exactly that many luminaires whole
    (default: any number, at least one)."""
    site = site or grid_site()
    camera = camera or table3_camera()
    if n < 1:
        raise OptionError(f"n must be at least 1, got {n}")
    if in_view is not None and not 1 <= in_view <= len(site.luminaires):
        raise OptionError(f"in_view must be between 1 and {len(site.luminaires)}, got {in_view}")
    rng = np.random.default_rng(seed)
    kept_rotation, kept_position, kept_view, kept_pixels = [], [], [], []
    accepted, draws = 0, 0
    while accepted < n:
        m = max(256, 4 * (n - accepted))
        draws += m
        if draws > 10_000 * n + 1_000_000:
            raise OptionError(f"no camera drawn sees {in_view} luminaires whole; widen the ranges")
        poses = upward_poses(rng, m, room, height_range, tilt_deg)
        view, pixels = luminaires_in_view(camera, site, poses, margin_px)
        count = view.sum(axis=1)
        keep = np.flatnonzero(count == in_view if in_view is not None else count >= 1)[: n - accepted]
        kept_rotation.append(poses.rotation[keep])
        kept_position.append(poses.position[keep])
        kept_view.append(view[keep])
        hidden = np.repeat(~view[keep], 4, axis=1)
        kept_pixels.append(np.where(hidden[..., None], np.nan, pixels[keep]))
        accepted += keep.size
    poses = Pose(np.concatenate(kept_rotation), np.concatenate(kept_position))
    return CeilingScenes(camera, site, poses, np.concatenate(kept_view), np.concatenate(kept_pixels), seed)
