"""The public entry point `solve_points`: the pose from any K >= 3 known points, each at its own
pixel sigma and map error if given (what it returns: `result.PoseResult`)."""

from __future__ import annotations

import numpy as np

from .. import status
from ..checks import as_float_array, finite, positive_scalar, trailing_shape
from ..errors import CameraError, DegenerateGeometryError, NonFiniteError, OptionError, ShapeError
from ..model.camera import Camera
from ..model.pose import Pose
from ..solvers import DEFAULT_REFINE, DEFAULT_SIGMA_PX
from ..solvers.optim.points import solve_points as solve_point_batch
from .options import DEFAULT_MAX_REPROJECTION, POINTS_OPTIONS, SolveOptions, merged
from .priors import bounds_box, gravity_priors
from .result import NO_POSE, STATUS_NAME_ROWS, STATUS_NAMES, PoseResult
from .weighted import point_sigmas, solve_weighted


def _check_points(points, camera, world_points):
    """points as (N, K, 2) and whether one scene was given, world_points as (K, 3)."""
    if not isinstance(camera, Camera):
        raise CameraError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    world = as_float_array(world_points, "world_points")
    if world.ndim != 2 or world.shape[1] != 3 or world.shape[0] < 3:
        raise ShapeError(f"world_points must have shape (K, 3) with K >= 3, got {world.shape}")
    finite(world, "world_points")
    array = trailing_shape(points, "points", (world.shape[0], 2))
    unseen = np.isnan(array)
    if np.isinf(array).any() or (unseen.any(axis=-1) != unseen.all(axis=-1)).any():
        raise NonFiniteError("points must be finite, or a row of NaN for a point not seen")
    single = array.ndim == 2
    batch = array[None] if single else array
    if batch.shape[0] == 0:
        raise ShapeError("points holds an empty batch (N = 0)")
    return batch, single, world


def _world_sigmas(world_sigma_m, count: int) -> np.ndarray | None:
    """world_sigma_m as (K,) metres >= 0, or None where it is None or all zero."""
    if world_sigma_m is None:
        return None
    array = as_float_array(world_sigma_m, "world_sigma_m")
    if array.ndim == 0:
        array = np.full(count, float(array))
    if array.shape != (count,):
        raise ShapeError(f"world_sigma_m must be one number or one per point, ({count},), got shape {array.shape}")
    if not (np.isfinite(array).all() and (array >= 0).all()):
        raise OptionError(f"world_sigma_m must be finite metres >= 0, got {array.tolist()}")
    return array if array.any() else None


def solve_points(
    points,
    camera: Camera,
    world_points,
    sigma_px=DEFAULT_SIGMA_PX,
    max_reprojection: float = DEFAULT_MAX_REPROJECTION,
    gravity=None,
    gravity_sigma=None,
    bounds=None,
    world_sigma_m=None,
    *,
    options: SolveOptions | None = None,
) -> PoseResult:
    """The camera's pose from K >= 3 known points, by maximum likelihood as `solve`'s "ml" from a
    luminaire's corners (`solvers/points.py`).

    points: (K, 2) or (N, K, 2) float, pixels (u right, v down) of the points, a row of NaN for
        a point not seen.
    camera: the calibrated `Camera`.
    world_points: (K, 3) float, metres: the points in the world, K >= 3, coplanar or not.
    sigma_px: the pixel noise's standard deviation, for the covariance and the chi-square tests
        ("ambiguous", "inconsistent": docs/conventions.md); one number for all points, (K,) one
        per point (its u and v alike) or (K, 2) one per point and coordinate (u, v), for the
        weighted maximum-likelihood pose (`vlcpose.estimation.weighted`: the core's solve, then its minima
        polished at these weights).
    max_reprojection: a pose whose reprojection RMS exceeds this fraction of the diagonal of the
        seen points' bounding box is "inconsistent".
    gravity, gravity_sigma, bounds: as `solve`'s for "ml".
    world_sigma_m: how well the points' positions are known, m (the standard deviation of each
        coordinate: a tape-measured map), one number or (K,); None or 0 for exact points. Each
        point's pixel sigma then grows by its position's error projected through the pose,
        sqrt(sigma_px^2 + (J_k sigma_w)^2) with J_k the projection's Jacobian in world metres,
        the pose solved again at those sigmas until they settle (`vlcpose.estimation.weighted`); the
        covariance and the tests are those of the combined noise.
    options: a `SolveOptions` whose fields given are among sigma_px, max_reprojection, gravity,
        gravity_sigma, bounds and refine (the refinement's tunables); an option given both there
        and as a keyword raises `OptionError`.

    Returns a `PoseResult` (method "ml") with covariance and alternative as `solve`'s. Three
    points fit several poses exactly: a scene of three with more than one is "ambiguous". For one
    scene, fewer than three points seen or points that admit no pose raise
    `DegenerateGeometryError`; in a batch such a scene gets a NaN pose and status "degenerate".

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> result = vlcpose.solve_points(points, camera, luminaire.vertices_world, sigma_px=0.5)
    >>> result.status, np.round(result.pose.position, 3).tolist()
    ('ok', [3.126, 2.201, 0.359])
    """
    refine = DEFAULT_REFINE
    if options is not None:
        keywords = {"sigma_px": sigma_px, "max_reprojection": max_reprojection, "gravity": gravity}
        keywords.update(gravity_sigma=gravity_sigma, bounds=bounds)
        defaults = (DEFAULT_SIGMA_PX, DEFAULT_MAX_REPROJECTION, None, None, None)
        given = merged(options, {k: v for (k, v), default in zip(keywords.items(), defaults) if v is not default})
        others = sorted(set(given) - set(POINTS_OPTIONS))
        if others:
            raise OptionError(f"solve_points takes options {list(POINTS_OPTIONS)}, not {others}")
        sigma_px = given.get("sigma_px", DEFAULT_SIGMA_PX)
        max_reprojection = given.get("max_reprojection", DEFAULT_MAX_REPROJECTION)
        gravity, gravity_sigma, bounds = given.get("gravity"), given.get("gravity_sigma"), given.get("bounds")
        refine = given.get("refine", DEFAULT_REFINE)
    probability = refine.test_probability
    batch, single, world = _check_points(points, camera, world_points)
    max_reprojection = positive_scalar(max_reprojection, "max_reprojection")
    try:
        sigmas = point_sigmas(sigma_px, world.shape[0])
    except ValueError as exc:
        raise OptionError(f"sigma_px {exc}") from None
    world_sigmas = _world_sigmas(world_sigma_m, world.shape[0])
    if world_sigmas is not None and sigmas is None:
        sigmas = np.full(world.shape[0], positive_scalar(sigma_px, "sigma_px"))
    if sigmas is None:
        sigma = positive_scalar(sigma_px, "sigma_px")
        priors = gravity_priors(gravity, gravity_sigma, batch.shape[0], sigma)
        rotation, position, alt_rotation, alt_position, covariance, codes, rms = solve_point_batch(
            batch, camera, world, sigma, probability, max_reprojection, priors, bounds_box(bounds), refine
        )
    else:
        # The weighted polish (`weighted.py`) refines without a prior: refused, not ignored.
        if gravity is not None or bounds is not None:
            what = "world_sigma_m" if world_sigmas is not None else "sigma_px: one sigma per point"
            raise OptionError(
                f"{what} does not take gravity= or bounds= (yet); give one pixel sigma and exact points with them"
            )

        def core(scenes, sigma):
            return solve_point_batch(scenes, camera, world, sigma, probability, max_reprojection, options=refine)

        rotation, position, alt_rotation, alt_position, covariance, codes, rms = solve_weighted(
            batch, camera, world, sigmas, core, probability, max_reprojection, world_sigmas
        )
    if single:
        code = int(codes[0])
        if code == status.DEGENERATE:
            raise DegenerateGeometryError(
                "points: fewer than three points seen, or no pose puts them all in front of the camera"
            )
        alternative = NO_POSE
        if code == status.AMBIGUOUS:
            alternative = Pose._trusted(alt_rotation[0], alt_position[0])
        return PoseResult._trusted(
            Pose._trusted(rotation[0], position[0]),
            float(rms[0]),
            code == status.OK,
            status.NAMES[code],
            "ml",
            batch[0],
            covariance[0],
            alternative,
        )
    names = np.take(STATUS_NAME_ROWS, codes, axis=0).view(STATUS_NAMES.dtype).reshape(-1)
    return PoseResult._trusted(
        Pose._trusted(rotation, position),
        rms,
        codes == status.OK,
        names,
        "ml",
        batch,
        covariance,
        Pose._trusted(alt_rotation, alt_position),
    )
