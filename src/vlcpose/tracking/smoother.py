"""The Rauch-Tung-Striebel smoother along one hypothesis's trail (docs/tracking.md, "Smoother")."""

from __future__ import annotations

import numpy as np

from ..model import rotation as rot
from ..model.pose import Pose
from .model import _inject, _symmetric
from .state import _POSE, TrackedPose


def _smoothed(estimates: list[TrackedPose], trail, decided: bool, lost_sigma: float, doubted) -> list[TrackedPose]:
    """The RTS smoother along the likeliest hypothesis's trail (nodes (frame, filtered motion,
    prediction, transition, previous node, what it took)), from its last frame back to where it
    started; the frames before that start keep the filter's estimates. Given every frame, that
    hypothesis is the one the recording decided for (`decided`: its final probability reaches the
    Tracker's confidence): its frames then take the status of what it did with them (a frame that
    was "ambiguous" to the filter is "tracked" in hindsight, a prediction whose smoothed position
    standard deviation exceeds `lost_sigma` is "lost") and its own covariance; otherwise the
    filter's statuses stay, and each frame's covariance is the smoothed one plus the filter's
    whole covariance where the filter had several hypotheses (the spread between them, which
    hindsight did not settle, taken at its largest). A frame in `doubted`, (T,) bool, where the
    filter could not place the frames, keeps the filter's "ambiguous" and the filter's covariance
    (with the smoothed pose): hindsight tells which branch, not where along a valley the camera
    was, and the later frames there share the earlier ones' bias, so they bring no news of it
    (docs/tracking.md, "Smoother")."""
    nodes = []
    while trail is not None:
        nodes.append(trail)
        trail = trail[4]
    nodes.reverse()
    out = list(estimates)
    later = nodes[-1][1]
    last = nodes[-1][0]
    out[last] = _estimate_of(later, estimates[last], nodes[-1][5], decided, lost_sigma, doubted[last])
    for node, following in zip(reversed(nodes[:-1]), reversed(nodes[1:])):
        filtered = node[1]
        prediction, transition = following[2], following[3]
        gain = np.linalg.solve(prediction.covariance, transition @ filtered.covariance).T
        error = np.concatenate(
            (
                rot.to_rotvec(later.rotation @ prediction.rotation.T),
                later.position - prediction.position,
                later.angular_velocity - prediction.angular_velocity,
                later.velocity - prediction.velocity,
            )
        )
        covariance = _symmetric(filtered.covariance + gain @ (later.covariance - prediction.covariance) @ gain.T)
        later = _inject(filtered, gain @ error, covariance)
        out[node[0]] = _estimate_of(later, estimates[node[0]], node[5], decided, lost_sigma, doubted[node[0]])
    return out


def _estimate_of(
    motion, filtered: TrackedPose, took: str, decided: bool, lost_sigma: float, doubted: bool
) -> TrackedPose:
    pose = Pose._trusted(motion.rotation.copy(), motion.position.copy())
    covariance = motion.covariance[_POSE, _POSE].copy()
    if not decided:
        if filtered.hypotheses > 1:
            covariance = covariance + filtered.covariance
        elif doubted:
            covariance = filtered.covariance.copy()
        status, probability = filtered.status, filtered.probability
    else:
        status, probability = {"started": "tracked"}.get(took, took), 1.0
        if status in ("predicted", "rejected") and np.linalg.eigvalsh(covariance[3:, 3:])[-1] > lost_sigma**2:
            status = "lost"
        elif doubted:
            status = "ambiguous"
        if doubted:
            covariance = filtered.covariance.copy()
    return TrackedPose(
        pose,
        covariance,
        motion.angular_velocity.copy(),
        motion.velocity.copy(),
        status,
        filtered.hypotheses,
        probability,
        filtered.alternative,
    )
