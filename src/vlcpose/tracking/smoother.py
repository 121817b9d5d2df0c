"""The Rauch-Tung-Striebel smoother along one hypothesis's trail (docs/tracking.md, "Smoother")."""

from __future__ import annotations

import numpy as np

from .. import rotation as rot
from .model import _inject, _symmetric


def _smoothed(estimates: list, trail) -> list:
    """The RTS smoother along the likeliest hypothesis's trail, from its last frame back to where
    it started; the frames before that start keep the filter's estimates."""
    nodes = []
    while trail is not None:
        nodes.append(trail)
        trail = trail[4]
    nodes.reverse()
    out = list(estimates)
    later = nodes[-1][1]
    out[nodes[-1][0]] = later
    for node, following in zip(reversed(nodes[:-1]), reversed(nodes[1:])):
        _, filtered, _, _, _ = node
        _, _, prediction, transition, _ = following
        gain = np.linalg.solve(prediction.covariance, transition @ filtered.covariance).T
        error = np.concatenate((rot.to_rotvec(later.rotation @ prediction.rotation.T),
                                later.position - prediction.position,
                                later.angular_velocity - prediction.angular_velocity,
                                later.velocity - prediction.velocity))
        covariance = _symmetric(filtered.covariance + gain @ (later.covariance - prediction.covariance) @ gain.T)
        later = _inject(filtered, gain @ error, covariance)
        out[node[0]] = later
    return out
