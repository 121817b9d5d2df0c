"""Hidden vertices recovered from edge lines (end of Section V, Fig. 2)."""

import numpy as np
from numba import njit

from ..checks import as_float_array
from ..errors import NonFiniteError, OcclusionError, ShapeError

# Edge lines are given as l12, l23, l34, l41; vertex k (0-based) lies on lines k-1 and k.
# Larger pixel coordinates are no camera's: they would only overflow the arithmetic.
MAX_PIXEL = 1e9
_ADJACENT_LINES = ((3, 0), (0, 1), (1, 2), (2, 3))


@njit(cache=True)
def all_visible(points) -> bool:
    """Whether every coordinate of points (N, 4, 2) is a finite pixel within +-MAX_PIXEL: the
    common case, checked in one compiled pass (NumPy's reductions cost more on one scene).
    Without an early exit, so that the loop runs in SIMD instructions: a batch is almost always
    all visible, and the pass costs a quarter of one that can stop (docs/performance.md,
    "Behind the comments" 15)."""
    values = points.ravel()
    outside = 0
    for i in range(values.size):
        outside += not abs(values[i]) <= MAX_PIXEL
    return outside == 0


def hidden_mask(points: np.ndarray) -> np.ndarray:
    """(N, 4) bools: which vertices are hidden (a NaN row). Raises on a partial NaN or infinity."""
    finite = np.isfinite(points)
    if finite.all():
        if np.abs(points).max() > MAX_PIXEL:
            raise NonFiniteError(f"points must be pixel coordinates within +-{MAX_PIXEL:g}")
        return np.zeros(points.shape[:2], dtype=bool)
    if np.any(np.abs(points[finite]) > MAX_PIXEL):
        raise NonFiniteError(f"points must be pixel coordinates within +-{MAX_PIXEL:g}")
    nan = np.isnan(points)
    if np.any(nan.any(axis=-1) & ~nan.all(axis=-1)):
        raise NonFiniteError("points: a vertex row has one NaN coordinate; a hidden vertex is a row of two NaNs")
    if np.any(np.isinf(points)):
        raise NonFiniteError("points must be finite pixel coordinates or NaN rows for hidden vertices")
    return nan.all(axis=-1)


def recover_hidden(points: np.ndarray, edge_lines, hidden: np.ndarray) -> np.ndarray:
    """Fill each hidden vertex with the intersection of its two adjacent edge lines.

    points: (N, 4, 2) float pixels, NaN rows where `hidden` (N, 4) is true.
    edge_lines: (4, 3) or (N, 4, 3), homogeneous lines (a, b, c), a u + b v + c = 0, in pixels,
    ordered l12, l23, l34, l41. Lines that meet at infinity give a NaN vertex, which the solver
    reports as degenerate.
    """
    if not hidden.any():
        return points
    if edge_lines is None:
        k = int(np.argwhere(hidden)[0, 1]) + 1
        raise OcclusionError(f"points: vertex P{k} is hidden (NaN) but no edge_lines were given to recover it")
    lines = as_float_array(edge_lines, "edge_lines")
    n = points.shape[0]
    if lines.shape == (4, 3):
        lines = np.broadcast_to(lines, (n, 4, 3))
    if lines.shape != (n, 4, 3):
        raise ShapeError(f"edge_lines must have shape (4, 3) or ({n}, 4, 3), got {lines.shape}")
    recovered = points.copy()
    for vertex, (first, second) in enumerate(_ADJACENT_LINES):
        scenes = hidden[:, vertex]
        if not scenes.any():
            continue
        a, b = lines[scenes, first], lines[scenes, second]
        for line, index in ((a, first), (b, second)):
            usable = np.all(np.isfinite(line), axis=-1) & (np.hypot(line[:, 0], line[:, 1]) > 0)
            if not usable.all():
                raise OcclusionError(
                    f"edge_lines: line {('l12', 'l23', 'l34', 'l41')[index]} is needed to recover hidden"
                    f" vertex P{vertex + 1} but is not a finite line with (a, b) != (0, 0)"
                )
        meet = np.cross(a, b)
        # Lines nearly parallel in the image meet far outside it: no usable vertex.
        scale = np.hypot(a[:, 0], a[:, 1]) * np.hypot(b[:, 0], b[:, 1])
        at_infinity = np.abs(meet[:, 2]) <= 1e-12 * scale
        w = np.where(at_infinity, np.nan, meet[:, 2])
        recovered[scenes, vertex] = meet[:, :2] / w[:, None]
    return recovered
