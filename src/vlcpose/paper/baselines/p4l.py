"""P4L [32], the conventional perspective-four-line method given the 3D-2D correspondences.

[32] estimates the pose of a rectangle from its two pairs of parallel image lines, which is
Section III's geometry (the normal from the two vanishing directions, the scale from the known
size) followed by the relative-to-absolute conversion the paper applies (Section VI-A). It is
implemented here as exactly that: vlcpose's "absolute" method. What makes it a baseline is that
its correspondences come from outside, not from VLC: the paper gives them "a random error rate
delta2 <= 10 %". Our model (docs/reproduction.md): per run, an error rate is drawn uniformly
in [0, delta2_max]; with that probability the correspondence is wrong, i.e. the image points
are assigned to the vertices with a cyclic shift of 1, 2 or 3 places (uniform), the mistakes a
matcher makes on a rectangle whose corners look alike.
"""

from __future__ import annotations

import numpy as np

from ...estimation.solving import solve
from ...model.camera import Camera
from ...model.luminaire import Luminaire


def p4l_poses(points: np.ndarray, camera: Camera, luminaire: Luminaire, seed: int, delta2_max: float = 0.10):
    """P4L poses for a batch. points: (N, 4, 2) pixels in the true vertex order.

    Returns (PoseResult, wrong (N,) bool: which runs had a wrong correspondence).
    """
    rng = np.random.default_rng(seed)
    n = points.shape[0]
    rate = rng.uniform(0.0, delta2_max, n)
    wrong = rng.uniform(0.0, 1.0, n) < rate
    shift = np.where(wrong, rng.integers(1, 4, n), 0)
    order = (np.arange(4)[None, :] + shift[:, None]) % 4
    assigned = np.take_along_axis(points, order[:, :, None], axis=1)
    return solve(assigned, camera, luminaire, method="absolute", max_reprojection=1e9), wrong
