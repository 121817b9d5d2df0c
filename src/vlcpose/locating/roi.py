"""A region-of-interest capture's side of the `Locator`: its geometry from the full key frame
once (the camera is taken to be still), each luminaire's transmitter found from its corners'
light as the frames arrive, then only the transmitter's patch read per frame."""

from __future__ import annotations

from collections import deque

import numpy as np

from ..association.panels import View, add_samples, continue_tracks, paper_geometry
from ..association.transmitter import SIGNAL_RADIUS, transmitter_of

# Frames whose corners' light is kept while a luminaire's transmitter is sought.
SEARCH_FRAMES = 1 << 16


class RegionOfInterest:
    """The luminaires of `key_frame` (H, W), detected by `locator.detect` into `locator.tracks`,
    and their light read in the region's frames (whose pixel (0, 0) is `locator.origin`)."""

    def __init__(self, key_frame: np.ndarray, locator):
        self.key_frame, self.origin = key_frame, locator.origin
        # Per luminaire: its view, the points read while its transmitter is sought (4 corners and
        # the centre, (5, 2)), the light read (since the last block once the transmitter is known)
        # and, while it is sought, the least and most light of each point so far (2, 5): their
        # spread tells the transmitter without going over the frames again.
        self.entries: list[tuple[View, np.ndarray, deque, np.ndarray]] = []
        for track, _ in continue_tracks(locator.tracks, 0, locator.detect(key_frame), lambda p: -1):
            ccw = track.seen[-1][1]
            bounds = np.array([np.full(5, np.inf), np.full(5, -np.inf)])
            self.entries.append(
                (View(track, None, ccw), np.vstack([ccw, track.centre]), deque(maxlen=SEARCH_FRAMES), bounds)
            )

    def read(self, index: int, time: float, image: np.ndarray) -> None:
        """The light of frame `index` at each luminaire: its five points while its transmitter is
        sought, then its transmitter's patch alone."""
        for view, points, light, bounds in self.entries:
            if view.corners is None:
                values = np.array([_patch_sum(image, point, self.origin) for point in points])
                light.append((index, time, values))
                np.minimum(bounds[0], values, out=bounds[0])
                np.maximum(bounds[1], values, out=bounds[1])
            else:
                light.append(_patch_sum(image, view.corners[0], self.origin))

    def block(self, indices: np.ndarray, times: np.ndarray) -> list[View]:
        """The views after a block of frames (indices, times (B,)): each luminaire's transmitter
        sought in the light read so far, the transmitter's light handed to its track."""
        for view, _, light, bounds in self.entries:
            if view.corners is None:
                # NaN for a point outside the region (never read), as transmitter_of takes it.
                t = transmitter_of(np.where(np.isfinite(bounds), bounds, np.nan).T) if light else -1
                if t < 0:
                    continue
                series = np.array([values for _, _, values in light]).T  # (5, frames read)
                view.corners = np.roll(view.ccw, -t, axis=0)
                view.track.windows.append(0)
                view.track.corners.append(view.corners)
                read_at = np.array([time for _, time, _ in light])
                add_samples(view.track, series[t], read_at, np.array([index for index, _, _ in light]))
                if len(self.entries) == 1:
                    paper_geometry(view, self.key_frame)
            else:
                add_samples(view.track, np.array(light, float), times, indices)
            light.clear()
        return [view for view, _, _, _ in self.entries]


def _patch_sum(image, corner, origin) -> float:
    """The summed light in the patch at `corner` (u, v) full-frame pixels of a region's image."""
    if not (np.isfinite(corner[0]) and np.isfinite(corner[1])):
        return np.nan
    r, c = int(round(corner[1])) - origin[0], int(round(corner[0])) - origin[1]
    rows, cols = image.shape
    if not (SIGNAL_RADIUS <= r < rows - SIGNAL_RADIUS and SIGNAL_RADIUS <= c < cols - SIGNAL_RADIUS):
        return np.nan
    return float(image[r - SIGNAL_RADIUS : r + SIGNAL_RADIUS + 1, c - SIGNAL_RADIUS : c + SIGNAL_RADIUS + 1].sum())
