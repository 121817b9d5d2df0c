"""Where a beacon's blob is: its centre in a window of sensor rows, and the centre's standard error.

A blob's light is W(r) E(r, c): the LED's light E (a disc, a saturated core in a glow, a
defocused LED's irregular patch) scaled, row by row, by the bands' wave W. Along a sensor row (c)
nothing is scaled differently, so any symmetric estimate is unbiased there; across the rows (r)
the bands hide and weigh parts of E. Two estimators, chosen per blob (`vision.beacons`):

- `outline_centre`: a circle fitted to the points where each lit row crosses half its own peak.
  A row's own peak carries its band's brightness, so for a disc of even light (a frosted globe,
  an LED's lens) the outline is the disc's whatever the bands; it is the estimator for a blob
  whose outline is a circle.
- `light_centroid`: the centroid of the blob's light over its band-closed support (the region
  the blob covers, dark bands included). A glow's smooth envelope, weighed by the bands'
  periodic wave, keeps its centroid: the bias is the envelope's spectrum at the bands'
  frequency, small for an envelope much wider than a band period (a saturated LED's glow is
  100-200 px across against periods of 10-25 rows). Its standard error adds that bias,
  estimated from the blob's own envelope over every phase of its bands, to the noise's.

Which of the two is nearer the truth was measured on the real photos and on rendered ones
(docs/photos.md, "Centre estimators").
"""

from __future__ import annotations

import math

import cv2
import numpy as np

# A row of a blob is lit when its peak reaches this fraction of the blob's peak; its outline
# is where the row crosses half its own peak (half the row's light, whatever its band).
_LIT_ROW = 0.3
_EDGE_LEVEL = 0.5
_GAUSS_NEWTON_STEPS = 6
_OUTLIER_SIGMAS = 4.0
_OUTLIER_FLOOR_PX = 2.5
# Phases of the bands over which a centroid's band bias is averaged.
_PHASES = 16
# A centroid's saturated-core weight and edge cut are centred on it: rounds to its fixed point.
_CENTROID_ROUNDS = 4
# A colour JPEG (a phone's, 4:2:0) codes its colours over blocks of 16 x 16 pixels: a
# centroid's error is judged by blocks of 16 lines on the photo's grid, whose errors are
# independent of each other's as a row's pixels' are not.
_BLOCK = 16


def outline_centre(smooth: np.ndarray, left_open: bool, right_open: bool):
    """The circle fitted to a blob's outline in its lit rows: (centre (2,) as (c, r), radius,
    covariance (2, 2) of (c, r), residual RMS, axis ratio of the outline's best ellipse), or
    None when the outline admits no circle. smooth: (R, C) the window (sensor rows as rows,
    background subtracted, median-filtered); an end of a row at an open side (the image's edge)
    is not outline and is left out."""
    lit = smooth.max(axis=1) >= _LIT_ROW * float(smooth.max())
    u, v = _edges(smooth, lit, left_open, right_open)
    fit = _fit_circle(u, v)
    if fit is None:
        return None
    centre, radius, covariance, residual = fit
    return centre, radius, covariance[:2, :2], residual, _axis_ratio(u, v)


def light_centroid(
    light: np.ndarray,
    support: np.ndarray,
    saturated: np.ndarray,
    wave: np.ndarray | None,
    period_rows: float,
    cut: tuple[bool, bool, bool, bool] = (False, False, False, False),
    without_core: bool = True,
    origin: tuple[int, int] = (0, 0),
):
    """The centroid of a blob's light: (centre (2,) as (c, r), covariance (2, 2) of (c, r)), or
    None where the image's edge leaves too little of the blob.

    light: (R, C) DN above the background (sensor rows as rows); support: (R, C) bool, the
    blob's band-closed region; saturated: (R, C) bool, its pixels at full scale; wave: (R,) the
    bands' fitted wave W(r) (max 1) or None for no bands; period_rows: its period; cut: whether
    the window's first row, last row, first column, last column is the image's edge;
    without_core: False keeps a saturated core in the centroid (for comparison: docs/photos.md);
    origin: the photo's (row, column) of the window's (0, 0), in the sensor's frame (the
    JPEG's blocks are the photo's).

    A saturated core's light is clipped by a different amount in every band (its extent grows
    with the band's brightness), which moves its centroid with the bands' phase; the core is left
    out with without_core, through a weight that rises from 0 at the farthest saturated pixel to 1
    one band period further out (a raised cosine: a step would put the bands' frequency into the
    weights); what remains, the glow, is unclipped and smooth. The region is kept to its part
    symmetric about the centre, and within the largest box symmetric about it that the image's
    edge leaves: a symmetric light keeps its centroid under a symmetric cut. All are centred on
    the centroid itself, iterated to its fixed point.

    Covariance: across the sensor's rows (c), the scatter of the centroids of blocks of 8 rows
    about the whole's (JPEG's 8 x 8 blocks and the noise vary from block to block; a row-wise
    model of independent pixels misses the first); across the rows (r), that of blocks of 8
    columns, plus, for a blob without a saturated core, the band bias: how far the centroid of
    its envelope moves as the bands' phase slides over it (`_band_bias`)."""
    base = np.where(support, np.maximum(light, 0.0), 0.0)
    # Indexed, not unpacked: NumPy's stubs type an array's items as its scalars.
    grid = np.indices(light.shape)
    rows, cols = grid[0], grid[1]
    weight = base
    centre = _centroid(weight, rows, cols)
    light_above = np.maximum(light, 0.0)
    for _ in range(_CENTROID_ROUNDS):
        inside, reach = _window(centre, rows, cols, light.shape, cut)
        # The region cut to what is symmetric about the centre: where a faint outskirt crosses
        # the noise in its last bright band at the top or the bottom is the bands' and the
        # noise's doing, a whole band of pixels at the blob's edge, far from its centre; and
        # where a neighbouring light's glow takes its share of the pixels, the other side goes too.
        weight = light_above * _symmetric(support, centre) * inside
        distance = np.hypot(cols - centre[0], rows - centre[1])
        core = float(distance[saturated & support].max()) + 1.0 if saturated.any() else 0.0
        if without_core and saturated.any():
            rise = np.clip((distance - core) / max(period_rows, 1.0), 0.0, 1.0)
            weight = weight * (0.5 - 0.5 * np.cos(np.pi * rise))
        # An edge nearer the centre than the core and a band period beyond leaves no glow to weigh.
        if reach < core + period_rows or not weight.sum() > 0:
            return None
        centre = _centroid(weight, rows, cols)
    var_c = _block_variance(weight, cols - centre[0], axis=0, start=origin[0])
    var_r = _block_variance(weight, rows - centre[1], axis=1, start=origin[1])
    if wave is not None and not (without_core and saturated.any()):
        # Without its core, what is left of a saturated blob, the glow, is smooth: its band bias
        # is small beside the blocks' scatter, which this estimate (from an envelope rebuilt
        # across the dark bands of a ring) overstates some threefold on the rendered photos
        # (docs/photos.md, "Centre estimators"). A blob of unclipped light keeps all of its
        # envelope, whose band bias is the centroid's largest error.
        var_r += _band_bias(weight.sum(axis=1), wave, period_rows) ** 2
    return centre, np.diag([var_c, var_r])


def core_centre(support: np.ndarray, saturated: np.ndarray, period_rows: float):
    """The centre of a blob's saturated core: the centroid of its saturated pixels with the dark
    bands across it closed along the readout (one band period), (centre (2,) as (c, r),
    covariance (2, 2) from blocks of 8 lines, as `light_centroid`'s); None without a core."""
    line = np.ones((int(period_rows) + 1, 1), np.uint8)
    core = cv2.morphologyEx((saturated & support).astype(np.uint8), cv2.MORPH_CLOSE, line).astype(float)
    if not core.sum() > 0:
        return None
    # Indexed, not unpacked: NumPy's stubs type an array's items as its scalars.
    grid = np.indices(core.shape)
    rows, cols = grid[0], grid[1]
    centre = _centroid(core, rows, cols)
    return centre, np.diag(
        [_block_variance(core, cols - centre[0], axis=0), _block_variance(core, rows - centre[1], axis=1)]
    )


def _symmetric(region: np.ndarray, centre) -> np.ndarray:
    """The part of the region whose point reflection about `centre` (c, r) is in it too."""
    rows, cols = np.nonzero(region)
    mirrored_rows = np.rint(2 * centre[1] - rows).astype(np.int64)
    mirrored_cols = np.rint(2 * centre[0] - cols).astype(np.int64)
    inside = (
        (mirrored_rows >= 0)
        & (mirrored_rows < region.shape[0])
        & (mirrored_cols >= 0)
        & (mirrored_cols < region.shape[1])
    )
    keep = np.zeros(rows.size, bool)
    keep[inside] = region[mirrored_rows[inside], mirrored_cols[inside]]
    symmetric = np.zeros_like(region)
    symmetric[rows[keep], cols[keep]] = True
    return symmetric


def _centroid(weight: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    total = float(weight.sum())
    return np.array([float((weight * cols).sum()) / total, float((weight * rows).sum()) / total])


def _window(centre, rows, cols, shape, cut):
    """(weight (R, C) in [0, 1], reach): the largest box symmetric about `centre` that the
    image's cut edges leave (its edge pixels weighed by the share of them inside, so that the
    box moves smoothly with the centre), and its half-width towards the nearest cut edge (inf
    where none cuts)."""
    inside = np.ones(shape)
    nearest = math.inf
    for axis, (low_cut, high_cut) in ((1, cut[:2]), (0, cut[2:])):
        if not (low_cut or high_cut):
            continue
        coordinate = rows if axis == 1 else cols
        position, size = centre[axis], shape[0] if axis == 1 else shape[1]
        reach = min(position if low_cut else math.inf, size - 1 - position if high_cut else math.inf)
        inside = inside * np.clip(max(reach, 0.0) + 0.5 - np.abs(coordinate - position), 0.0, 1.0)
        nearest = min(nearest, reach)
    return inside, nearest


def _block_variance(weight: np.ndarray, offset: np.ndarray, axis: int, start: int = 0) -> float:
    """The variance of a weighted centroid's coordinate (offset: each pixel's from the centroid)
    from the scatter of its blocks of `_BLOCK` lines along `axis` (0: blocks of rows, 1: of
    columns), on the photo's grid of blocks (`start`: the photo's line of the window's first):
    sum_b (W_b d_b)^2 / W^2 with d_b a block's centroid offset, times nb / (nb - 1)."""
    lines = weight.shape[0] if axis == 0 else weight.shape[1]
    block = (np.arange(lines) + start) // _BLOCK
    block -= block[0]
    block = block[:, None] if axis == 0 else block[None, :]
    block = np.broadcast_to(block, weight.shape).ravel()
    count = int(block.max()) + 1
    totals = np.bincount(block, weight.ravel(), count)
    moments = np.bincount(block, (weight * offset).ravel(), count)
    used = totals > 0
    if used.sum() < 2:
        return float(lines) ** 2 / 12.0
    total = float(totals.sum())
    # A block's W_b d_b is its moment about the whole's centroid; they sum to zero.
    return float((moments[used] ** 2).sum()) / total**2 * used.sum() / (used.sum() - 1)


def _band_bias(row_light: np.ndarray, wave: np.ndarray, period_rows: float) -> float:
    """The RMS, over the bands' phase, of how far the bands move the centroid of the blob's
    envelope: the envelope is the rows' weighed light divided by the wave where the wave is at
    least half its peak, interpolated across the dark bands between; it is then weighed by the
    wave slid by each of `_PHASES` phases, and its centroid's shifts are averaged in squares."""
    rows = np.arange(row_light.size, dtype=float)
    bright = wave >= 0.5
    if bright.sum() < 2:
        return float(row_light.size) / math.sqrt(12.0)
    envelope = np.interp(rows, rows[bright], row_light[bright] / wave[bright])
    total = envelope.sum()
    if not total > 0:
        return float(row_light.size) / math.sqrt(12.0)
    centre = float((envelope * rows).sum() / total)
    one_period = rows < period_rows
    shifts = []
    for phase in np.arange(_PHASES) / _PHASES:
        # The wave is periodic: slid by a fraction of its period, read back onto the rows.
        slid = np.interp(
            (rows + phase * period_rows) % period_rows, rows[one_period], wave[one_period], period=period_rows
        )
        weighed = envelope * slid
        shifts.append(float((weighed * rows).sum() / weighed.sum()) - centre)
    return math.sqrt(float(np.mean(np.square(shifts))))


def _edges(window: np.ndarray, lit: np.ndarray, left_open: bool, right_open: bool):
    """Sub-pixel outline points of the lit rows of `window`: where each row first and last
    crosses half its peak. Returns (u, v) arrays (u along the rows); an end at an open side is
    left out."""
    rows = np.flatnonzero(lit)
    values = window[rows]
    level = (_EDGE_LEVEL * values.max(axis=1))[:, None]
    above = values >= level
    width = values.shape[1]
    first = np.argmax(above, axis=1)
    last = width - 1 - np.argmax(above[:, ::-1], axis=1)
    points_u, points_v = [], []
    for ends, step, open_side in ((first, -1, left_open), (last, 1, right_open)):
        outside = ends + step
        inner = (outside >= 0) & (outside < width)
        if open_side:
            inner &= (ends > 0) if step < 0 else (ends < width - 1)
        k = np.flatnonzero(inner)
        a, b = values[k, ends[k]], values[k, outside[k]]
        # Linear interpolation of the crossing between the last pixel above and the first below.
        fraction = (a - level[k, 0]) / np.maximum(a - b, 1e-6)
        points_u.append(ends[k] + step * fraction)
        points_v.append(rows[k].astype(float))
    return np.concatenate(points_u), np.concatenate(points_v)


def _fit_circle(u: np.ndarray, v: np.ndarray):
    """Geometric least-squares circle through outline points (n,), refitted once without the
    points off it by more than 4 robust standard deviations (a hot pixel or a glint in a row):
    (centre (2,), radius, covariance (3, 3) of (cu, cv, radius), residual RMS), or None when the
    points admit none. u runs along the sensor's rows, v across them (v whole rows); the
    covariance is the independent-point one but for cu's variance, clustered by row (below)."""
    fit = _geometric_circle(u, v)
    if fit is None:
        return None
    residual = np.hypot(u - fit[0], v - fit[1]) - fit[2]
    spread = 1.4826 * np.median(np.abs(residual - np.median(residual)))
    keep = np.abs(residual) <= max(_OUTLIER_SIGMAS * spread, _OUTLIER_FLOOR_PX)
    if not keep.all():
        fit = _geometric_circle(u[keep], v[keep], start=fit)
        if fit is None:
            return None
    cu, cv, radius = fit
    u, v = u[keep], v[keep]
    du, dv = u - cu, v - cv
    distance = np.maximum(np.hypot(du, dv), 1e-9)
    residual = distance - radius
    jacobian = np.column_stack((-du / distance, -dv / distance, -np.ones_like(u)))
    normal = jacobian.T @ jacobian
    if u.size < 6 or np.linalg.cond(normal) > 1e10:
        return None
    inverse = np.linalg.inv(normal)
    variance = float(residual @ residual) / (u.size - 3)
    covariance = variance * inverse
    # Along the sensor's rows (u here), the fit's independent-point error overstates the
    # centre's: most of the outline's scatter is common to a row's two ends (its band's
    # brightness, the blur from the rows above and below, a saturated row's wider outline),
    # and a shift common to both ends moves the row's midpoint not at all. So that coordinate's
    # variance is the sandwich estimate clustered by sensor row, A (sum_rows g g^T) A with
    # A = (J^T J)^-1 and g a row's sum of J_i^T r_i, in which only the difference of a row's two
    # ends counts (with the usual small-sample factors). Across the rows (v), those row-common
    # shifts do move the centre, and neighbouring rows share them (the blur, JPEG's blocks of 8
    # rows): that coordinate's variance is the sandwich clustered by blocks of `_BLOCK` rows.
    for coordinate, size in ((0, 1), (1, _BLOCK)):
        clustered = _clustered(inverse, jacobian * residual[:, None], np.floor(v / size).astype(np.int64), u.size)
        if clustered is not None:
            covariance[coordinate, coordinate] = clustered[coordinate, coordinate]
    covariance[0, 1] = covariance[1, 0] = 0.0
    return fit[:2], float(radius), covariance, math.sqrt(float(np.mean(residual**2)))


def _clustered(inverse: np.ndarray, scores: np.ndarray, cluster: np.ndarray, points: int):
    """The sandwich covariance A (sum_clusters g g^T) A, g a cluster's sum of `scores` (n, p),
    with the small-sample factors; None for fewer than two clusters."""
    labels, index = np.unique(cluster, return_inverse=True)
    if labels.size < 2:
        return None
    sums = np.zeros((labels.size, scores.shape[1]))
    np.add.at(sums, index, scores)
    factor = labels.size / (labels.size - 1) * (points - 1) / (points - scores.shape[1])
    return factor * inverse @ (sums.T @ sums) @ inverse


def _geometric_circle(u: np.ndarray, v: np.ndarray, start=None):
    """(cu, cv, radius) minimising the points' distances to the circle by Gauss-Newton, from
    `start` or from Kasa's algebraic fit; None for fewer than six points or no circle."""
    if u.size < 6:
        return None
    if start is None:
        design = np.column_stack((u, v, np.ones_like(u)))
        solution, *_ = np.linalg.lstsq(design, u * u + v * v, rcond=None)
        cu, cv = solution[0] / 2, solution[1] / 2
        radius_sq = solution[2] + cu * cu + cv * cv
        if not radius_sq > 0:
            return None
        start = (cu, cv, math.sqrt(radius_sq))
    params = np.array(start, float)
    for _ in range(_GAUSS_NEWTON_STEPS):
        du, dv = u - params[0], v - params[1]
        distance = np.maximum(np.hypot(du, dv), 1e-9)
        jacobian = np.column_stack((-du / distance, -dv / distance, -np.ones_like(u)))
        step, *_ = np.linalg.lstsq(jacobian, params[2] - distance, rcond=None)
        params += step
    return params if np.all(np.isfinite(params)) and params[2] > 0 else None


def _axis_ratio(u: np.ndarray, v: np.ndarray) -> float:
    """The minor over the major axis of the ellipse fitted to the outline points (n,)."""
    if u.size < 5:
        return 0.0
    axes = cv2.fitEllipse(np.column_stack((u, v)).astype(np.float32)[:, None, :])[1]
    return float(min(axes) / max(axes)) if max(axes) > 0 else 0.0
