"""The solvers, one name each: the table `solve`, the CLI and the benchmarks dispatch through.

Every solver has the signature `solver(observation, luminaire, **options) -> Estimate`, where
`observation` holds the batch of N scenes' pixels and the camera, and reconstructs Section
III's camera-frame luminaire from them when asked. For an observation of a single scene a
solver may return a `SceneEstimate` instead, without the batch axis.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..checks import as_float_array, positive_scalar
from ..errors import OptionError
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from .minimal import absolute_orientation, vp4l, vp4l_height
from .minimal.camera_frame import CameraFrameLuminaire, reconstruct
from .minimal.vp4l import Estimate, SceneEstimate
from .optim import lockstep, ml
from .optim.options import DEFAULT as DEFAULT_REFINE
from .optim.options import TEST_PROBABILITY as TEST_PROBABILITY
from .optim.options import RefineOptions
from .priors import bounds_box, gravity_priors

DEFAULT_STEPS = (0.10, 0.01)
DEFAULT_SIGMA_PX = 1.0
_NO_HEIGHTS = np.empty(0)


class Observation(NamedTuple):
    """One batch of N scenes as the solvers see it: points (N, 4, 2) pixels, hidden vertices
    recovered; the camera; the luminaire's area S (m^2); `solve`'s max_reprojection, for a
    solver that assesses its own poses; and whether the caller gave one scene (N = 1), which
    lets a solver return a `SceneEstimate`. An immutable record: it is made for every call of
    `solve`, where a frozen dataclass would cost more than a single scene's solver."""

    points: np.ndarray
    camera: Camera
    area: float
    max_reprojection: float
    single: bool = False

    def reconstruct(self) -> CameraFrameLuminaire:
        """Section III's reconstruction from the points, computed on each call (each solver asks
        once; the maximum-likelihood solver does its own, fused with the rest of its pass)."""
        return reconstruct(self.camera.rays(self.points), self.area)


def _camera_height(camera_height, n: int):
    if camera_height is None:
        return None
    heights = as_float_array(camera_height, "camera_height")
    if heights.shape not in ((), (n,)):
        raise OptionError(f"camera_height must be a scalar or have shape ({n},), got {heights.shape}")
    if not np.all(np.isfinite(heights)):
        raise OptionError("camera_height must be finite")
    return heights


def _search_range(luminaire: Luminaire, room_height, steps) -> tuple[float, tuple[float, ...]]:
    if room_height is None:
        room_height = float(luminaire.vertices_world[:, 2].max())
        if room_height <= 0:
            raise OptionError(
                "room_height is needed: the luminaire is not above z = 0, so the default"
                " search range [0, highest vertex] is empty"
            )
    room_height = positive_scalar(room_height, "room_height")
    try:
        steps = tuple(positive_scalar(s, "steps") for s in steps)
    except TypeError as exc:
        raise OptionError(f"steps must be a sequence of positive step lengths, got {steps!r}") from exc
    if not steps or any(b >= a for a, b in zip(steps, steps[1:])):
        raise OptionError(f"steps must be non-empty and strictly decreasing, got {steps!r}")
    if steps[0] > room_height:
        raise OptionError(f"steps[0] = {steps[0]} exceeds room_height = {room_height}")
    return room_height, steps


def vp4l_basic(observation: Observation, luminaire: Luminaire, *, camera_height=None) -> Estimate:
    """Section IV, eqs. (17)-(28): for a level luminaire; t_z by eq. (28) unless `camera_height` is given."""
    heights = _camera_height(camera_height, observation.points.shape[0])
    return vp4l.basic(observation.reconstruct(), luminaire, heights)


def vp4l_dh(
    observation: Observation, luminaire: Luminaire, *, camera_height=None, room_height=None, steps=DEFAULT_STEPS
) -> Estimate:
    """Section V: 2D localisation, eqs. (29)-(30) and (20)-(26), when `camera_height` is known;
    else 3D localisation by the K-step search of eqs. (31)-(36) over [0, `room_height`] (default:
    the luminaire's highest vertex) with grid steps `steps` in metres."""
    heights = _camera_height(camera_height, observation.points.shape[0])
    if heights is not None:
        return vp4l_height.dh_plan(observation.reconstruct(), luminaire, heights)
    room_height, steps = _search_range(luminaire, room_height, steps)
    return vp4l_height.dh_search(observation.reconstruct(), luminaire, room_height, steps)


def vp4l_algorithm(
    observation: Observation, luminaire: Luminaire, *, camera_height=None, room_height=None, steps=DEFAULT_STEPS
) -> Estimate:
    """Algorithm 1: the basic algorithm when the luminaire is level (line 11), else V-P4L-DH."""
    if luminaire.is_level:
        if room_height is not None or tuple(steps) != DEFAULT_STEPS:
            _search_range(luminaire, room_height, steps)
        return vp4l_basic(observation, luminaire, camera_height=camera_height)
    return vp4l_dh(observation, luminaire, camera_height=camera_height, room_height=room_height, steps=steps)


def absolute(observation: Observation, luminaire: Luminaire) -> Estimate:
    """Section III's camera-frame vertices plus absolute orientation: any tilt, no height search."""
    return Estimate(*absolute_orientation.absolute(observation.reconstruct(), luminaire))


def maximum_likelihood(
    observation: Observation,
    luminaire: Luminaire,
    *,
    sigma_px=DEFAULT_SIGMA_PX,
    camera_height=None,
    gravity=None,
    gravity_sigma=None,
    bounds=None,
    refine: RefineOptions = DEFAULT_REFINE,
) -> Estimate | SceneEstimate:
    """The maximum-likelihood pose: Levenberg-Marquardt on the reprojection error, started from
    both branches of the planar ambiguity (from the luminaire's homography), the
    absolute-orientation pose and V-P4L, keeping only poses with every vertex in front of the
    camera (`lockstep.solve_batch`).

    The V-P4L start is Algorithm 1 with `camera_height` when it is given or the luminaire is
    level; for a tilted luminaire of unknown height it is V-P4L-DH's 2D localisation (Section
    V-A) at the absolute-orientation pose's height, since the K-step search of Section V-B would
    cost more than the whole refinement and lands in the same basin.

    sigma_px: the pixel noise's standard deviation, for the covariance and the chi-square tests
    (status "ambiguous" when a second minimum is as plausible, "inconsistent" when the best is
    not plausible).

    gravity, gravity_sigma: the direction of gravity (down) in the camera frame, (3,) or (N, 3)
    unit, and its standard deviation in radians (`vlcpose.solvers.priors.gravity_priors`): the pose is
    then the maximum a posteriori one, its covariance and its chi-square tests include the
    prior's two degrees of freedom, and a gravity the image contradicts makes it "inconsistent".
    bounds: ((xmin, ymin, zmin), (xmax, ymax, zmax)) metres, the box the camera is in: a minimum
    outside (by more than 3 of its standard deviations) never wins; when all are, the status is
    "out-of-bounds".
    refine: the refinement's tunables and the tests' probability (`RefineOptions`).

    For a single scene it returns a `SceneEstimate` (`ml.solve_one`), for a batch an `Estimate`.
    """
    if sigma_px is not DEFAULT_SIGMA_PX:
        sigma_px = positive_scalar(sigma_px, "sigma_px")
    n = observation.points.shape[0]
    heights = None if camera_height is None else _camera_height(camera_height, n)
    priors = gravity_priors(gravity, gravity_sigma, n, sigma_px)
    box = bounds_box(bounds)
    # The defaults (every call but a few) as None: the compiled solvers' own tuple, no lookup.
    tuning = None
    if refine is not DEFAULT_REFINE:
        if not isinstance(refine, RefineOptions):
            raise OptionError(f"refine must be a vlcpose.RefineOptions, got {type(refine).__name__}")
        tuning = refine
    if observation.single:
        return ml.solve_one(
            observation.points,
            observation.camera,
            luminaire,
            np.nan if heights is None else float(heights.reshape(-1)[0]),
            sigma_px,
            refine.test_probability,
            observation.max_reprojection,
            priors,
            box,
            tuning,
        )
    heights = _NO_HEIGHTS if heights is None else np.ascontiguousarray(np.broadcast_to(heights, (n,)))
    rotation, position, alt_rotation, alt_position, covariance, codes, rms = lockstep.solve_batch(
        observation.points,
        observation.camera,
        luminaire,
        heights,
        sigma_px,
        refine.test_probability,
        observation.max_reprojection,
        priors,
        box,
        tuning,
    )
    return Estimate(rotation, position, codes, covariance, alt_rotation, alt_position, rms)


class SolverTable(dict):
    """The solvers by name, `vlcpose.solve`'s `method=`: each `solver(observation, luminaire,
    **options) -> Estimate` (this module's docstring), the options it takes its keyword-only
    parameters (`vlcpose.estimation.options.METHOD_OPTIONS`). A dict: iterate, index, test
    membership.

    "ml": maximum likelihood from four starts (covariance (6, 6), chi-square statuses);
    "absolute": Section III plus absolute orientation; "vp4l": the paper's Algorithm 1;
    "vp4l-basic": Section IV, a level luminaire; "vp4l-dh": Section V, a tilted one.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> sorted(vlcpose.SOLVERS)
    ['absolute', 'ml', 'vp4l', 'vp4l-basic', 'vp4l-dh']
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> for method in vlcpose.SOLVERS:  # (4, 2) pixels in, a pose out: position (3,) metres
    ...     print(method, np.round(vlcpose.solve(points, camera, luminaire, method).pose.position, 2).tolist())
    ml [3.13, 2.2, 0.36]
    absolute [3.13, 2.2, 0.36]
    vp4l [3.13, 2.2, 0.36]
    vp4l-basic [3.13, 2.2, 0.36]
    vp4l-dh [3.13, 2.2, 0.36]
    """


SOLVERS = SolverTable(
    {
        "ml": maximum_likelihood,
        "absolute": absolute,
        "vp4l": vp4l_algorithm,
        "vp4l-basic": vp4l_basic,
        "vp4l-dh": vp4l_dh,
    }
)
