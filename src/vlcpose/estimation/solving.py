"""The public entry points `solve` and `luminaire_in_camera` (`solve_points`: `solving_points`; what they
return: `result`)."""

from __future__ import annotations

import numpy as np

from .. import status
from ..checks import positive_scalar, trailing_shape
from ..errors import CameraError, DegenerateGeometryError, LuminaireError, OptionError, ShapeError
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..solvers import DEFAULT_SIGMA_PX, SOLVERS, Estimate, Observation, SceneEstimate
from ..solvers.minimal.camera_frame import REASON_NONE, REASON_TEXT
from .alternatives import alternatives, scene_alternatives
from .assessment import assess
from .occlusion import all_visible, hidden_mask, recover_hidden
from .options import DEFAULT_MAX_REPROJECTION, METHOD_OPTIONS, SolveOptions, merged
from .result import NO_POSE, STATUS_NAME_ROWS, STATUS_NAMES, LuminaireInCamera, PoseResult

DEFAULT_METHOD = "ml"
# The statuses `_mark_mirrored` leaves alone, as a table indexed by code.
_NOT_DOUBTFUL = np.isin(np.arange(STATUS_NAMES.size), status.FITTING + (status.DEGENERATE, status.NOT_LEVEL))
_OPTION_SETS = {name: frozenset(names) for name, names in METHOD_OPTIONS.items()}


def _check_inputs(points, camera, luminaire, edge_lines):
    if not isinstance(camera, Camera):
        raise CameraError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    if not isinstance(luminaire, Luminaire):
        raise LuminaireError(f"luminaire must be a vlcpose.Luminaire, got {type(luminaire).__name__}")
    array = trailing_shape(points, "points", (4, 2))
    single = array.ndim == 2
    batch = array[None] if single else array
    if batch.shape[0] == 0:
        raise ShapeError("points holds an empty batch (N = 0)")
    if edge_lines is not None and single:
        edge_lines = trailing_shape(edge_lines, "edge_lines", (4, 3), batch=False)
    if all_visible(np.ascontiguousarray(batch)):
        return batch, single
    return recover_hidden(batch, edge_lines, hidden_mask(batch)), single


def _raise_degenerate(observation: Observation, frame=None):
    """For one scene that has no pose: say why, from Section III's reconstruction (`frame`, or
    made here) if it failed."""
    reason = int((observation.reconstruct() if frame is None else frame).reason[0])
    if reason != REASON_NONE:
        raise DegenerateGeometryError(f"points: {REASON_TEXT[reason]}")
    raise DegenerateGeometryError("points: the solver found no finite pose for these points")


def luminaire_in_camera(points, camera: Camera, luminaire: Luminaire, edge_lines=None) -> LuminaireInCamera:
    """Section III, eqs. (3)-(12): the luminaire's unit normal and vertices in the camera frame.

    points: (4, 2) or (N, 4, 2) float, pixels of P1..P4 (a NaN row for a vertex hidden behind an
    occluder, recovered from `edge_lines`, see `solve`). For one scene, degenerate points raise
    `DegenerateGeometryError`; in a batch such scenes come back as NaN.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> vlcpose.luminaire_in_camera(points, camera, luminaire).vertices_camera.shape  # (4, 3), m
    (4, 3)
    """
    batch, single = _check_inputs(points, camera, luminaire, edge_lines)
    observation = Observation(batch, camera, luminaire.area, DEFAULT_MAX_REPROJECTION)
    frame = observation.reconstruct()
    if single and frame.reason[0] != REASON_NONE:
        _raise_degenerate(observation, frame)
    if single:
        return LuminaireInCamera(frame.normal_camera[0], frame.vertices_camera[0])
    return LuminaireInCamera(frame.normal_camera, frame.vertices_camera)


_REVERSED = [0, 3, 2, 1]


def _mark_mirrored(codes, points, camera, luminaire, method, max_reprojection, options):
    """Status "mirrored" for the doubtful scenes (not degenerate, not the basic method's level
    mismatch, and not fitting their points: `status.FITTING`) that the maximum-likelihood
    solver, with its chi-square test, trusts with p2 and p4 swapped but cannot fit in the order
    given. The strict test is what makes this a diagnosis: the looser checks of the paper's
    estimators could accept either order."""
    doubtful = ~np.take(_NOT_DOUBTFUL, codes)
    if not doubtful.any():
        return
    n = points.shape[0]
    subset = {
        k: (np.asarray(v)[doubtful] if _per_scene(k, v, n) else v)
        for k, v in options.items()
        if k in _OPTION_SETS["ml"]
    }
    candidates = points[doubtful]
    swapped = solve(
        candidates[:, _REVERSED], camera, luminaire, "ml", None, max_reprojection, check_mirror=False, **subset
    ).ok
    if method != "ml" and swapped.any():
        # The given order must fail the same strict test, not only the method's looser one.
        given = solve(
            candidates[swapped],
            camera,
            luminaire,
            "ml",
            None,
            max_reprojection,
            check_mirror=False,
            **{k: (v[swapped] if _per_scene(k, v, swapped.size) else v) for k, v in subset.items()},
        ).status
        given = np.isin(given, [status.NAMES[code] for code in status.FITTING])
        swapped[np.flatnonzero(swapped)[given]] = False
    codes[np.flatnonzero(doubtful)[swapped]] = status.MIRRORED


# The options that may give one value per scene, and the number of dimensions they then have:
# (N,) heights, (N, 3) gravity directions (a (3,) gravity is every scene's).
_PER_SCENE_NDIM = {"camera_height": 1, "gravity": 2}


def _per_scene(name: str, value, n: int) -> bool:
    """Whether option `name`'s `value` holds one entry per scene of a batch of n."""
    ndim = _PER_SCENE_NDIM.get(name)
    return ndim is not None and np.ndim(value) == ndim and np.shape(value)[0] == n


def _check_options(method: str, options: dict):
    if method not in SOLVERS:
        raise OptionError(f"method must be one of {sorted(SOLVERS)}, got {method!r}")
    if options.keys() <= _OPTION_SETS[method]:
        return
    unknown = sorted(set(options) - _OPTION_SETS[method])
    if unknown:
        raise OptionError(f"method {method!r} takes options {list(METHOD_OPTIONS[method])}, not {unknown}")


def _solve_options(options: SolveOptions | None, keywords: dict, max_reprojection, check_mirror):
    """A call's options (`merged`), with max_reprojection and check_mirror taken out: (the
    method's options, max_reprojection, check_mirror)."""
    given = merged(options, keywords)
    for name, value, default in (
        ("max_reprojection", max_reprojection, DEFAULT_MAX_REPROJECTION),
        ("check_mirror", check_mirror, None),
    ):
        if value is not default and name in given:
            raise OptionError(f"an option given twice, as a keyword and in options: {name}= and options.{name}")
    max_reprojection = given.pop("max_reprojection", max_reprojection)
    check_mirror = given.pop("check_mirror", check_mirror)
    return given, max_reprojection, check_mirror


def solve(
    points,
    camera: Camera,
    luminaire: Luminaire,
    method: str = DEFAULT_METHOD,
    edge_lines=None,
    max_reprojection: float = DEFAULT_MAX_REPROJECTION,
    check_mirror: bool | None = None,
    *,
    options: SolveOptions | None = None,
    **keywords,
) -> PoseResult:
    """The camera's pose from the image of one luminaire.

    points: (4, 2) or (N, 4, 2) float, pixels (u right, v down) of P1..P4 in the luminaire's
        broadcast order. A row of NaN marks a hidden vertex, recovered as the intersection of its
        two adjacent lines in `edge_lines`.
    camera: the calibrated `Camera`; luminaire: the decoded `Luminaire`.
    method: a name in `vlcpose.SOLVERS`: "ml" (default: maximum likelihood, at the Cramer-Rao
        bound), "absolute" (Section III plus absolute orientation), or the paper's "vp4l"
        (Algorithm 1), "vp4l-basic" (Section IV), "vp4l-dh" (Section V).
    edge_lines: (4, 3) or (N, 4, 3) float, image lines l12, l23, l34, l41 as (a, b, c) with
        a u + b v + c = 0, needed only for hidden vertices.
    max_reprojection: a pose whose reprojection RMS exceeds this fraction of the luminaire's
        longer image diagonal gets status "inconsistent" (the V-P4L estimates are not
        maximum-likelihood, so their residual has no chi-square law to test against; this
        catches the height search of eqs. (34)-(36) settling in a wrong basin).
    check_mirror: re-solve every doubtful scene by maximum likelihood with the order reversed
        (p1, p4, p3, p2); if that one is trustworthy and the given order is not, the scene's
        status becomes "mirrored" (a square luminaire cannot tell). Default: on for "ml", off
        for the paper's methods, whose loose fits leave many scenes doubtful and would make
        the check cost more than the solve.
    options: a `SolveOptions`, the options below (and max_reprojection, check_mirror) as one value;
        an option given both there and as a keyword raises `OptionError`.
    keywords: the method's options (`METHOD_OPTIONS`): sigma_px (pixels; ml), camera_height (scalar or (N,),
        metres; ml, vp4l, vp4l-basic, vp4l-dh), room_height (metres) and steps (metres, coarse to
        fine; vp4l, vp4l-dh); for ml also gravity ((3,) or (N, 3), the unit direction of gravity,
        down, in the camera frame, as an IMU at rest measures it) with gravity_sigma (radians,
        its standard deviation per axis across the direction): the pose is then the maximum a
        posteriori one, its covariance and chi-square tests include the prior; and bounds
        (((xmin, ymin, zmin), (xmax, ymax, zmax)) metres, the box the camera is in): a minimum
        outside never wins, and an ambiguous pair with one pose outside resolves to the other;
        refine (a `RefineOptions`, ml): the refinement's tunables.

    For one scene, points that admit no pose raise `DegenerateGeometryError`; in a batch such a
    scene gets a NaN pose and status "degenerate". Any pose the solver doubts has `.ok` false.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> result = vlcpose.solve(points, camera, luminaire, sigma_px=0.5)
    >>> result.status, np.round(result.pose.position, 3).tolist()
    ('ok', [3.126, 2.201, 0.359])
    >>> np.round(100 * np.sqrt(np.diag(result.covariance)[3:]), 1).tolist()  # position sd, cm
    [3.3, 3.8, 1.6]
    """
    given = keywords
    if options is not None:
        given, max_reprojection, check_mirror = _solve_options(options, keywords, max_reprojection, check_mirror)
    _check_options(method, given)
    if max_reprojection is not DEFAULT_MAX_REPROJECTION:
        max_reprojection = positive_scalar(max_reprojection, "max_reprojection")
    batch, single = _check_inputs(points, camera, luminaire, edge_lines)
    observation = Observation(batch, camera, luminaire.area, max_reprojection, single)
    estimate = SOLVERS[method](observation, luminaire, **given)
    mirror = method == DEFAULT_METHOD if check_mirror is None else check_mirror
    if single:
        if not isinstance(estimate, SceneEstimate):
            estimate = _first_scene(estimate, batch, camera, luminaire, max_reprojection)
        return _scene_result(estimate, observation, luminaire, method, max_reprojection, mirror, given)

    # Scenes Section III could not reconstruct carry a NaN pose, which assess marks degenerate.
    codes = estimate.status
    rotation, position = estimate.rotation, estimate.position
    rms = estimate.reprojection_rms
    if rms is None:
        codes = codes.copy()
        rms = assess(rotation, position, codes, batch, camera, luminaire.vertices_world, max_reprojection)
    ok = codes == status.OK
    if mirror and not ok.all():
        codes = codes.copy()
        _mark_mirrored(codes, batch, camera, luminaire, method, max_reprojection, given)
        ok = codes == status.OK
    alternative, second = None, (None, None, None)
    if estimate.alternative_rotation is not None:
        alternative = Pose._trusted(estimate.alternative_rotation, estimate.alternative_position)
        if estimate.covariance is not None:
            second = alternatives(
                camera,
                luminaire,
                Pose._trusted(rotation, position),
                alternative,
                codes == status.AMBIGUOUS,
                batch,
                rms,
                *_noise(given),
            )
    names = np.take(STATUS_NAME_ROWS, codes, axis=0).view(STATUS_NAMES.dtype).reshape(-1)
    return PoseResult._trusted(
        Pose._trusted(rotation, position), rms, ok, names, method, batch, estimate.covariance, alternative, *second
    )


def _noise(options: dict):
    """The pixel noise, the gravity direction and its prior's standard deviation (None, None for
    no prior) of a call of "ml" with these options, as the solver takes them."""
    gravity = options.get("gravity")
    return (
        float(options.get("sigma_px", DEFAULT_SIGMA_PX)),
        gravity,
        None if gravity is None else options.get("gravity_sigma"),
    )


def _first_scene(estimate: Estimate, points, camera, luminaire, max_reprojection) -> SceneEstimate:
    """A one-row `Estimate` as a `SceneEstimate`, assessed (`assess`) if its solver did not."""
    codes, rms = estimate.status, estimate.reprojection_rms
    if rms is None:
        codes = codes.copy()
        rms = assess(
            estimate.rotation, estimate.position, codes, points, camera, luminaire.vertices_world, max_reprojection
        )
    rotation, position = estimate.rotation[0], estimate.position[0]
    rotation.setflags(write=False)
    position.setflags(write=False)
    alternative_rotation, alternative_position = estimate.alternative_rotation, estimate.alternative_position
    ambiguous = codes[0] == status.AMBIGUOUS and alternative_rotation is not None and alternative_position is not None
    return SceneEstimate(
        rotation,
        position,
        int(codes[0]),
        None if estimate.covariance is None else estimate.covariance[0],
        alternative_rotation[0] if ambiguous and alternative_rotation is not None else None,
        alternative_position[0] if ambiguous and alternative_position is not None else None,
        float(rms[0]),
    )


def _scene_result(
    scene: SceneEstimate, observation: Observation, luminaire, method, max_reprojection, mirror, options
) -> PoseResult:
    """`solve`'s result for one scene: raises if it has no pose, checks the mirror order if
    asked. A maximum-likelihood result (it has a covariance) always carries an alternative, the
    shared NaN pose when the scene is not ambiguous."""
    code = scene.status
    if code == status.DEGENERATE:
        _raise_degenerate(observation)
    if code != status.OK and mirror:
        codes = np.array([code], dtype=np.int8)
        _mark_mirrored(codes, observation.points, observation.camera, luminaire, method, max_reprojection, options)
        code = int(codes[0])
    pose = Pose._trusted(scene.rotation, scene.position, read_only=True)
    alternative, second = None, (None, None, None)
    if scene.covariance is not None:
        alternative = NO_POSE
        if scene.alternative_rotation is not None and scene.alternative_position is not None:
            alternative = Pose._trusted(scene.alternative_rotation, scene.alternative_position, read_only=True)
        second = scene_alternatives(
            observation.camera,
            luminaire,
            pose,
            alternative,
            code == status.AMBIGUOUS,
            observation.points[0],
            scene.reprojection_rms,
            *_noise(options),
        )
    return PoseResult._trusted(
        pose,
        scene.reprojection_rms,
        code == status.OK,
        status.NAMES[code],
        method,
        observation.points[0],
        scene.covariance,
        alternative,
        *second,
    )


def __getattr__(name: str):
    # `solve_points` lives in solving_points (which imports this module); imported from here, as
    # code of before imports it (`from vlcpose.solving import solve_points`), it is that one.
    if name == "solve_points":
        from .solving_points import solve_points

        return solve_points
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
