"""The public entry points `solve` and `luminaire_in_camera`, and the result they return."""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from . import status
from ._checks import positive_scalar, trailing_shape
from .camera import Camera
from .assessment import assess
from .errors import CameraError, DegenerateGeometryError, LuminaireError, OptionError, ShapeError
from .luminaire import Luminaire
from .occlusion import hidden_mask, recover_hidden
from .pose import Pose
from .solvers import SOLVERS
from .solvers.camera_frame import REASON_NONE, REASON_TEXT, CameraFrameLuminaire, reconstruct


@dataclass(frozen=True, eq=False)
class PoseResult:
    """What `solve` returns, for one scene or a batch of N.

    pose: the estimated `Pose` (a NaN pose where status is "degenerate").
    reprojection_rms: float or (N,), pixels: RMS distance between the image points and the
        luminaire's vertices projected through `pose`.
    ok: bool or (N,) bools: whether the pose is trustworthy (status "ok").
    status: str or (N,) str: "ok" or why not (see `vlcpose.status.MEANINGS`).
    method: the solver's name.
    points: (4, 2) or (N, 4, 2) pixels the pose was fitted to, hidden vertices recovered.
    """

    pose: Pose
    reprojection_rms: float | np.ndarray
    ok: bool | np.ndarray
    status: str | np.ndarray
    method: str
    points: np.ndarray

    def __len__(self) -> int:
        return len(self.pose)


@dataclass(frozen=True, eq=False)
class LuminaireInCamera:
    """Section III's result: normal_camera (3,) or (N, 3), unit, pointing away from the camera;
    vertices_camera (4, 3) or (N, 4, 3), metres, P_1^c..P_4^c."""

    normal_camera: np.ndarray
    vertices_camera: np.ndarray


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
    hidden = hidden_mask(batch)
    if edge_lines is not None and single:
        edge_lines = trailing_shape(edge_lines, "edge_lines", (4, 3), batch=False)
    recovered = recover_hidden(batch, edge_lines, hidden)
    return recovered, single


def _frame(points, camera, luminaire) -> CameraFrameLuminaire:
    return reconstruct(camera.rays(points), luminaire.area)


def _raise_if_degenerate(reason: np.ndarray):
    if reason[0] != REASON_NONE:
        raise DegenerateGeometryError(f"points: {REASON_TEXT[int(reason[0])]}")


def luminaire_in_camera(points, camera: Camera, luminaire: Luminaire, edge_lines=None) -> LuminaireInCamera:
    """Section III, eqs. (3)-(12): the luminaire's unit normal and vertices in the camera frame.

    points: (4, 2) or (N, 4, 2) float, pixels of P1..P4 (a NaN row for a vertex hidden behind an
    occluder, recovered from `edge_lines`, see `solve`). For one scene, degenerate points raise
    `DegenerateGeometryError`; in a batch such scenes come back as NaN.
    """
    batch, single = _check_inputs(points, camera, luminaire, edge_lines)
    frame = _frame(batch, camera, luminaire)
    if single:
        _raise_if_degenerate(frame.reason)
        return LuminaireInCamera(frame.normal_camera[0], frame.vertices_camera[0])
    return LuminaireInCamera(frame.normal_camera, frame.vertices_camera)


def _check_options(method: str, options: dict):
    if method not in SOLVERS:
        raise OptionError(f"method must be one of {sorted(SOLVERS)}, got {method!r}")
    allowed = [p.name for p in inspect.signature(SOLVERS[method]).parameters.values() if p.kind is p.KEYWORD_ONLY]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise OptionError(f"method {method!r} takes options {allowed}, not {unknown}")


DEFAULT_MAX_REPROJECTION = 0.1
_STATUS_NAMES = np.array([status.NAMES[code] for code in range(max(status.NAMES) + 1)])


def solve(
    points,
    camera: Camera,
    luminaire: Luminaire,
    method: str = "vp4l",
    edge_lines=None,
    max_reprojection: float = DEFAULT_MAX_REPROJECTION,
    **options,
) -> PoseResult:
    """The camera's pose from the image of one luminaire.

    points: (4, 2) or (N, 4, 2) float, pixels (u right, v down) of P1..P4 in the luminaire's
        broadcast order. A row of NaN marks a hidden vertex, recovered as the intersection of its
        two adjacent lines in `edge_lines`.
    camera: the calibrated `Camera`; luminaire: the decoded `Luminaire`.
    method: a name in `vlcpose.SOLVERS`: "vp4l" (Algorithm 1), "vp4l-basic" (Section IV) or
        "vp4l-dh" (Section V).
    edge_lines: (4, 3) or (N, 4, 3) float, image lines l12, l23, l34, l41 as (a, b, c) with
        a u + b v + c = 0, needed only for hidden vertices.
    max_reprojection: a pose whose reprojection RMS exceeds this fraction of the luminaire's
        longer image diagonal gets status "inconsistent" (the V-P4L estimates are not
        maximum-likelihood, so their residual has no chi-square law to test against; this
        catches the height search of eqs. (34)-(36) settling in a wrong basin).
    options: the method's keywords: camera_height (scalar or (N,), metres; vp4l, vp4l-basic,
        vp4l-dh), room_height (metres) and steps (metres, coarse to fine; vp4l, vp4l-dh).

    For one scene, points that admit no pose raise `DegenerateGeometryError`; in a batch such a
    scene gets a NaN pose and status "degenerate". Any pose the solver doubts has `.ok` false.
    """
    _check_options(method, options)
    max_reprojection = positive_scalar(max_reprojection, "max_reprojection")
    batch, single = _check_inputs(points, camera, luminaire, edge_lines)
    frame = _frame(batch, camera, luminaire)
    if single:
        _raise_if_degenerate(frame.reason)
    estimate = SOLVERS[method](frame, luminaire, **options)

    # Scenes Section III could not reconstruct carry a NaN pose, which assess marks degenerate.
    codes = estimate.status.copy()
    rotation, position = estimate.rotation, estimate.position
    rms = assess(rotation, position, codes, batch, camera, luminaire.vertices_world, max_reprojection)
    if single and codes[0] == status.DEGENERATE:
        raise DegenerateGeometryError("points: the solver found no finite pose for these points")
    pose = Pose._trusted(rotation, position)
    names = _STATUS_NAMES[codes]
    ok = codes == status.OK
    if single:
        return PoseResult(pose[0], float(rms[0]), bool(ok[0]), str(names[0]), method, batch[0])
    return PoseResult(pose, rms, ok, names, method, batch)
