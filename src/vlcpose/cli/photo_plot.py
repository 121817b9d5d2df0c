"""`vlcpose locate PHOTO --site SITE --plot FILE`: the photo with what `locate_image` made of it.

The whole photo (shown at most `_SHOWN_PX` wide: a 32-megapixel photo drawn pixel for pixel
makes a figure of hundreds of megabytes) with each blob circled and labelled with its measured
tone and the beacon it was assigned (or why not), the site's beacons reprojected through the
pose (and through the alternative's, for "ambiguous"); below it, a crop of each blob at full
resolution, where the bands and the reprojection's offset from the centre can be seen.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import VlcposeError

_SHOWN_PX = 2000
_CROPS = 8


def plot_photo(path, image, camera, site, located) -> None:
    """Draw `located` (a photo's evidence, `Located.photo`) over `image` to `path` (any Matplotlib format)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grey = image if image.ndim == 2 else image.mean(axis=2)
    step = max(1, math.ceil(max(grey.shape) / _SHOWN_PX))
    blobs = located.blobs.blobs[:_CROPS]
    reprojected = _reprojected(camera, site, located.result.pose if located.result is not None else None)
    alternative = _reprojected(camera, site, located.alternative)
    columns = max(len(blobs), 1)
    figure = plt.figure(figsize=(max(12, 2 * columns), 11))
    grid = figure.add_gridspec(2, columns, height_ratios=(4, 1))
    overview = figure.add_subplot(grid[0, :])
    # Each shown pixel is the brightest of its step x step block: a blob of a few pixels'
    # bright band must not vanish in the decimation.
    h, w = (grey.shape[0] // step) * step, (grey.shape[1] // step) * step
    shown = grey[:h, :w].reshape(h // step, step, w // step, step).max(axis=(1, 3))
    overview.imshow(
        shown,
        cmap="gray",
        extent=(-0.5, w - 0.5, h - 0.5, -0.5),
        interpolation="nearest",
        vmin=0,
        vmax=max(float(shown.max()), 1.0),
    )
    for k, blob in enumerate(located.blobs.blobs):
        _mark_blob(overview, k, blob, located, site, label=True)
    _mark_beacons(overview, reprojected, alternative, site)
    for rejected in located.blobs.rejected:
        overview.plot(*rejected.centre, "x", color="tab:gray", ms=6)
        overview.annotate(
            rejected.reason, rejected.centre, color="tab:gray", fontsize=7, xytext=(4, 4), textcoords="offset points"
        )
    overview.set_xlim(-0.5, grey.shape[1] - 0.5)
    overview.set_ylim(grey.shape[0] - 0.5, -0.5)
    overview.set_title(_title(located, site) + "\n" + located.reason, fontsize=9)
    overview.set_xlabel("u (px)")
    overview.set_ylabel("v (px)")
    for k, blob in enumerate(blobs):
        axis = figure.add_subplot(grid[1, k])
        reach = 2.0 * blob.radius_px + 4
        u0, u1 = int(max(blob.centre[0] - reach, 0)), int(min(blob.centre[0] + reach + 1, grey.shape[1]))
        v0, v1 = int(max(blob.centre[1] - reach, 0)), int(min(blob.centre[1] + reach + 1, grey.shape[0]))
        axis.imshow(
            grey[v0:v1, u0:u1], cmap="gray", extent=(u0 - 0.5, u1 - 0.5, v1 - 0.5, v0 - 0.5), interpolation="nearest"
        )
        _mark_blob(axis, k, blob, located, site, label=False)
        _mark_beacons(axis, reprojected, alternative, site, labels=False)
        axis.set_xlim(u0 - 0.5, u1 - 0.5)
        axis.set_ylim(v1 - 0.5, v0 - 0.5)
        axis.set_title(_blob_label(k, located, site), fontsize=7)
        axis.tick_params(labelsize=6)
    figure.tight_layout()
    try:
        figure.savefig(path, dpi=100)
    except (OSError, ValueError) as exc:
        raise VlcposeError(f"cannot write the plot {str(path)!r}: {exc}") from exc
    finally:
        plt.close(figure)


def _reprojected(camera, site, pose):
    """(B, 2) pixels of the site's beacons through `pose`, or None."""
    if pose is None:
        return None
    return camera.project(pose.world_to_camera(site.beacon_positions))


def _blob_label(k, located, site) -> str:
    tone = located.tones[k].frequency
    measured = "no tone" if not math.isfinite(tone) else f"{tone:.0f} Hz"
    beacon = located.beacon[k]
    taken = f"-> {site.beacon_frequencies[beacon]:g} Hz" if beacon >= 0 else f"({located.assignment.status[k]}, unused)"
    return f"blob {k}: {measured} {taken}"


def _mark_blob(axis, k, blob, located, site, label: bool) -> None:
    from matplotlib.patches import Circle

    used = located.beacon[k] >= 0
    colour = "tab:green" if used else "tab:orange"
    axis.add_patch(Circle(blob.centre, blob.radius_px, fill=False, color=colour, lw=1))
    axis.plot(*blob.centre, ".", color=colour, ms=3)
    if label:
        axis.annotate(
            _blob_label(k, located, site),
            blob.centre,
            color=colour,
            fontsize=8,
            xytext=(8, -8),
            textcoords="offset points",
        )


def _mark_beacons(axis, reprojected, alternative, site, labels: bool = True) -> None:
    for pixels, colour, name in ((reprojected, "tab:red", "pose"), (alternative, "tab:cyan", "alternative")):
        if pixels is None:
            continue
        axis.plot(pixels[:, 0], pixels[:, 1], "+", color=colour, ms=10, mew=1.2, label=f"beacons through the {name}")
        if labels:
            for pixel, frequency in zip(pixels, site.beacon_frequencies):
                if np.isfinite(pixel).all():
                    axis.annotate(
                        f"{frequency:g}", pixel, color=colour, fontsize=7, xytext=(-10, 8), textcoords="offset points"
                    )
    if labels and (reprojected is not None or alternative is not None):
        axis.legend(loc="lower right", fontsize=8)


def _title(located, site) -> str:
    if located.result is None:
        return f"status {located.status}: no pose ({len(located.blobs.blobs)} blobs)"
    x, y, z = located.result.pose.position
    sigma = 100 * np.sqrt(np.diag(located.result.covariance)[3:])
    used = int((located.beacon >= 0).sum())
    return (
        f"status {located.status}: position ({x:.3f}, {y:.3f}, {z:.3f}) m, sd ({sigma[0]:.2f}, {sigma[1]:.2f},"
        f" {sigma[2]:.2f}) cm; {used} of {len(located.blobs.blobs)} blobs used,"
        f" {site.beacon_frequencies.size} beacons"
    )
