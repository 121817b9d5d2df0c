"""What `solve` ("ml") says of an ambiguous scene's second pose: its covariance, its reprojection
RMS and the pixels' likelihood ratio of the two (`PoseResult.alternative_covariance`,
`alternative_reprojection_rms`, `alternative_likelihood`), so that a tracker can weigh the two
wells by the pixels (docs/tracking.md, "The bank of hypotheses")."""

from __future__ import annotations

import numpy as np

from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..solvers.optim.ml import maximum_likelihood
from ..solvers.optim.options import TEST_PROBABILITY
from ..solvers.priors import gravity_priors
from .bounds import crlb

# A single scene without an alternative: read-only, one instance for every result.
_NO_COVARIANCE = np.full((6, 6), np.nan)
_NO_COVARIANCE.setflags(write=False)


def reprojection_rms(camera: Camera, luminaire: Luminaire, pose: Pose, points: np.ndarray) -> np.ndarray:
    """The RMS distance, pixels (N,), between points (N, 4, 2) and the luminaire's vertices
    projected through the batch `pose` (N); NaN where a vertex is behind the camera."""
    vertices = pose.world_to_camera(np.broadcast_to(luminaire.vertices_world, (len(pose), 4, 3)))
    squared = np.sum((camera.project(vertices) - points) ** 2, axis=(1, 2))
    return np.where((vertices[..., 2] > 0).all(axis=1), np.sqrt(0.25 * squared), np.nan)


def merged(camera: Camera, luminaire: Luminaire, pose: Pose, alternative: Pose, points, sigma_px, priors) -> np.ndarray:
    """Whether each alternative pose (batch, N) is no minimum of its own but the other end of a
    valley whose minimum is `pose` (`minima.merged_branch`): refined from it (the
    maximum-likelihood refinement alone, `ml.maximum_likelihood`), it comes nearer `pose` than
    itself. (N,) bool; points (N, 4, 2); priors (N, 4) or None, `refinement.prior_of`'s."""
    starts = (np.ascontiguousarray(alternative.rotation[:, None]), np.ascontiguousarray(alternative.position[:, None]))
    _, position, *_ = maximum_likelihood(
        starts, points, camera, luminaire.vertices_world, sigma_px, TEST_PROBABILITY, priors
    )
    return np.linalg.norm(position - pose.position, axis=1) < np.linalg.norm(position - alternative.position, axis=1)


def alternatives(
    camera: Camera,
    luminaire: Luminaire,
    pose: Pose,
    alternative: Pose,
    ambiguous: np.ndarray,
    points: np.ndarray,
    rms: np.ndarray,
    sigma_px: float,
    gravity=None,
    gravity_sigma: float | None = None,
):
    """The alternative poses' (batch `alternative`, N; `pose` the first ones) covariance
    (N, 6, 6), reprojection RMS (N,) pixels and likelihood ratio to the first poses (N,), for the
    scenes where `ambiguous` (N,) bool; NaN elsewhere. points (N, 4, 2) and rms (N,) pixels are
    the first poses'; sigma_px the pixel noise; gravity ((3,) or (N, 3)) and gravity_sigma, rad,
    the gravity prior's (None for none): the covariance is then the maximum a posteriori one's,
    as `solve`'s own. The ratio is exp(-(C_alt - C) / (2 sigma_px^2)) for a second minimum; 1
    for the far end of a merged valley (`merged`), whose cost there, at the branch start, bounds
    the valley's from above only: the data do not tell where in the valley the camera is."""
    n = ambiguous.shape[0]
    covariance, alternative_rms, likelihood = np.full((n, 6, 6), np.nan), np.full(n, np.nan), np.full(n, np.nan)
    taken = np.flatnonzero(ambiguous & np.isfinite(alternative.position).all(axis=1))
    if taken.size:
        poses = alternative[taken]
        covariance[taken] = crlb(camera, luminaire, poses, sigma_px, gravity_sigma)
        alternative_rms[taken] = reprojection_rms(camera, luminaire, poses, points[taken])
        # Sums of squares are 4 RMS^2; the likelihood exp(-C / (2 sigma^2)).
        likelihood[taken] = np.exp(-2.0 * (alternative_rms[taken] ** 2 - rms[taken] ** 2) / sigma_px**2)
        priors = gravity_priors(
            None if gravity is None else _rows(gravity, n)[taken], gravity_sigma, taken.size, sigma_px
        )
        valley = merged(camera, luminaire, pose[taken], poses, points[taken], sigma_px, priors)
        likelihood[taken[valley]] = 1.0
    return covariance, alternative_rms, likelihood


def _rows(gravity, n: int) -> np.ndarray:
    """gravity (3,) or (N, 3) as (N, 3)."""
    return np.broadcast_to(np.asarray(gravity, dtype=float), (n, 3))


def scene_alternatives(
    camera,
    luminaire,
    pose: Pose,
    alternative: Pose | None,
    ambiguous: bool,
    points,
    rms,
    sigma_px,
    gravity,
    gravity_sigma,
):
    """`alternatives` for one scene: (6, 6), float, float (a shared read-only NaN covariance where
    the scene is not ambiguous, which costs a single call nothing)."""
    if not ambiguous or alternative is None:
        return _NO_COVARIANCE, float("nan"), float("nan")
    covariance, alternative_rms, likelihood = alternatives(
        camera,
        luminaire,
        Pose(pose.rotation[None], pose.position[None]),
        Pose(alternative.rotation[None], alternative.position[None]),
        np.array([True]),
        points[None],
        np.array([rms]),
        sigma_px,
        None if gravity is None else np.reshape(gravity, (1, 3)),
        gravity_sigma,
    )
    return covariance[0], float(alternative_rms[0]), float(likelihood[0])
