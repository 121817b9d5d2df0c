"""What a solve returns: `PoseResult` (a pose or a batch of them, with its status, covariance and
alternative) and `LuminaireInCamera`; the status names as the solvers' codes index them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import status
from ..model.pose import Pose

STATUS_NAMES = np.array([status.NAMES[code] for code in range(max(status.NAMES) + 1)])


# Each name as a row of its characters' code points: `np.take` of rows costs about half of
# indexing the array of names itself (docs/performance.md, "Behind the comments" 1).
STATUS_NAME_ROWS = STATUS_NAMES.view(np.uint32).reshape(STATUS_NAMES.size, -1)


# Where each of ROS's pose covariance parameters (x, y, z, rotation about X, Y, Z) stands in ours
# (rotation about X, Y, Z, then x, y, z).
ROS_ORDER = np.array([3, 4, 5, 0, 1, 2])


# The alternative of a single scene that has none; read-only, so one instance serves every result.
NO_POSE = Pose._trusted(np.full((3, 3), np.nan), np.full(3, np.nan))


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
    covariance: (6, 6) or (N, 6, 6), the covariance of (rotation perturbation, position) at the
        pixel sigma (docs/conventions.md, "Uncertainty"), for the maximum-likelihood method;
        None for the others, whose estimates are not efficient.
    alternative: for "ml", the second pose of an "ambiguous" scene (NaN where there is none):
        a second minimum within the chi-square bound, or, where the planar ambiguity's two wells
        have merged into one valley, the other branch's pose that the data do not exclude
        (docs/paper.md, "Two wells merged").
    alternative_covariance: for "ml", (6, 6) or (N, 6, 6), the first-order covariance at the
        alternative pose (the formula of `covariance`, `vlcpose.crlb`), NaN where there is none;
        None for the other methods.
    alternative_reprojection_rms: for "ml", float or (N,) pixels, the RMS of the alternative
        pose's reprojection (NaN where there is none); None for the other methods.
    alternative_likelihood: for "ml", float or (N,), the pixels' likelihood at the alternative
        pose over theirs at `pose`, exp(-(C_alt - C) / (2 sigma_px^2)) with C the sums of squares
        (4 RMS^2): 1 for two wells that fit equally, near 0 for one the pixels disfavour; NaN
        where there is none; None for the other methods. The tracker weighs the two poses by it.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> result = vlcpose.solve(points, camera, luminaire, sigma_px=0.5)
    >>> result.status, result.ok, result.covariance.shape, result.ros_covariance().shape
    ('ok', True, (6, 6), (6, 6))
    >>> batch = vlcpose.solve(np.stack([points, points]), camera, luminaire, sigma_px=0.5)
    >>> len(batch), batch.status.tolist(), batch.pose.position.shape
    (2, ['ok', 'ok'], (2, 3))
    """

    pose: Pose
    reprojection_rms: float | np.ndarray
    ok: bool | np.ndarray
    status: str | np.ndarray
    method: str
    points: np.ndarray
    covariance: np.ndarray | None = None
    alternative: Pose | None = None
    alternative_covariance: np.ndarray | None = None
    alternative_reprojection_rms: float | np.ndarray | None = None
    alternative_likelihood: float | np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.pose)

    def ros_covariance(self) -> np.ndarray | None:
        """`covariance` in the order of ROS's geometry_msgs/PoseWithCovariance: the position
        (x, y, z), m, then the rotation about the world's fixed X, Y and Z axes, rad. The same
        small world-frame rotation as `covariance`'s, so its blocks only swap places
        (docs/conventions.md, "Uncertainty"). (6, 6) or (N, 6, 6), row-major as the message's 36
        numbers; None where `covariance` is."""
        if self.covariance is None:
            return None
        return self.covariance[..., ROS_ORDER, :][..., ROS_ORDER]

    @classmethod
    def _trusted(
        cls,
        pose,
        reprojection_rms,
        ok,
        status,
        method,
        points,
        covariance,
        alternative,
        alternative_covariance=None,
        alternative_reprojection_rms=None,
        alternative_likelihood=None,
    ) -> PoseResult:
        """A result of `solve`'s own making, set without the frozen dataclass's per-field
        __setattr__ (which costs a tenth of a single-scene call)."""
        result = object.__new__(cls)
        fields = result.__dict__
        fields["pose"], fields["reprojection_rms"], fields["ok"], fields["status"] = pose, reprojection_rms, ok, status
        fields["method"], fields["points"], fields["covariance"], fields["alternative"] = (
            method,
            points,
            covariance,
            alternative,
        )
        fields["alternative_covariance"] = alternative_covariance
        fields["alternative_reprojection_rms"] = alternative_reprojection_rms
        fields["alternative_likelihood"] = alternative_likelihood
        return result


@dataclass(frozen=True, eq=False)
class LuminaireInCamera:
    """Section III's result: normal_camera (3,) or (N, 3), unit, pointing away from the camera;
    vertices_camera (4, 3) or (N, 4, 3), metres, P_1^c..P_4^c.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> seen = vlcpose.luminaire_in_camera(points, camera, luminaire)
    >>> seen.normal_camera.shape, seen.vertices_camera.shape
    ((3,), (4, 3))
    """

    normal_camera: np.ndarray
    vertices_camera: np.ndarray
