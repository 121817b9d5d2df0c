"""A frame's pose from the luminaires usable in it (`association.panels.View`s, decoded or named):
one luminaire by `vlcpose.solve` on its corners and edge lines (the paper's V-P4L), several by
`solve_points` (ml) on all their corners, its covariance at the noise their fit's residuals show
(`estimation.residual_noise`) unless asked otherwise."""

from __future__ import annotations

import numpy as np

from ..association.order import lines_for, p_order
from ..errors import VlcposeError
from ..estimation.residual_noise import at_residual_noise
from ..estimation.result import PoseResult
from ..estimation.solving import solve
from ..estimation.solving_points import solve_points
from ..model.camera import Camera
from ..model.pose import Pose
from ..status import Status

# solve_points' pixel noise where several luminaires are solved together and none is given.
POINTS_SIGMA_PX = 0.1
# What several luminaires' covariance is stated at: their residuals' noise, or sigma_px.
POINTS_NOISE = ("residuals", "sigma_px")


def pose_of_views(
    usable: list,
    camera: Camera,
    method: str,
    sigma_px: float | None,
    points_noise: str,
    position_sigma: float,
    options: dict,
) -> PoseResult:
    """The pose of one frame from `usable` (Views whose track has a luminaire; one or several),
    as `Locator` documents its method, sigma_px, points_noise and options; position_sigma: the
    site's map error, m (0 for exact positions)."""
    if len(usable) == 1:
        view = usable[0]
        luminaire = view.track.luminaire
        order = p_order(luminaire)
        points = np.where(view.hidden[order][:, None], np.nan, view.corners[order])
        given = dict(options)
        if sigma_px is not None and method == "ml":
            given["sigma_px"] = sigma_px
        try:
            return solve(points, camera, luminaire, method=method, edge_lines=lines_for(order, view.lines), **given)
        except VlcposeError:
            return _degenerate(points)
    points = np.concatenate([v.corners[p_order(v.track.luminaire)] for v in usable])
    world = np.concatenate([v.track.luminaire.vertices_world for v in usable])
    sigma = POINTS_SIGMA_PX if sigma_px is None else sigma_px
    result = solve_points(points, camera, world, sigma_px=sigma, world_sigma_m=position_sigma or None)
    # A map's error shows in the residuals too, but the same in every frame: the site states its share.
    if points_noise == "residuals" and position_sigma == 0:
        return at_residual_noise(result, sigma, int(np.isfinite(points[:, 0]).sum()))
    return result


def _degenerate(points) -> PoseResult:
    nan = Pose._trusted(np.full((3, 3), np.nan), np.full(3, np.nan))
    return PoseResult(nan, np.nan, False, Status.DEGENERATE, "none", np.asarray(points, float))
