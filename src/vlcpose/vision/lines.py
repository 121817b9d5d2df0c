"""Image lines: homogeneous (a, b, c) with a u + b v + c = 0, in pixels."""

import numpy as np


def fit_line(samples: np.ndarray) -> np.ndarray:
    """Total-least-squares lines (N, 3), (a, b, c) with a^2 + b^2 = 1, through points (N, K, 2)."""
    centre = samples.mean(axis=1)
    offset = samples - centre[:, None]
    scatter = np.einsum("nki,nkj->nij", offset, offset)
    _, vectors = np.linalg.eigh(scatter)
    normal = vectors[:, :, 0]
    return np.column_stack((normal, -np.einsum("nk,nk->n", normal, centre)))
