"""The solvers, one name each: the table `solve`, the CLI and the benchmarks dispatch through.

Every solver has the signature `solver(frame, luminaire, **options) -> Estimate`, where
`frame` is Section III's camera-frame luminaire for a batch of N scenes.
"""

from __future__ import annotations

import numpy as np

from .._checks import as_float_array, positive_scalar
from ..errors import OptionError
from ..luminaire import Luminaire
from . import vp4l
from .camera_frame import CameraFrameLuminaire

DEFAULT_STEPS = (0.10, 0.01)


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
            raise OptionError("room_height is needed: the luminaire is not above z = 0, so the default"
                              " search range [0, highest vertex] is empty")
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


def vp4l_basic(frame: CameraFrameLuminaire, luminaire: Luminaire, *, camera_height=None) -> vp4l.Estimate:
    """Section IV, eqs. (17)-(28): for a level luminaire; t_z by eq. (28) unless `camera_height` is given."""
    heights = _camera_height(camera_height, frame.normal_camera.shape[0])
    return vp4l.basic(frame, luminaire, heights)


def vp4l_dh(
    frame: CameraFrameLuminaire, luminaire: Luminaire, *, camera_height=None, room_height=None, steps=DEFAULT_STEPS
) -> vp4l.Estimate:
    """Section V: 2D localisation, eqs. (29)-(30) and (20)-(26), when `camera_height` is known;
    else 3D localisation by the K-step search of eqs. (31)-(36) over [0, `room_height`] (default:
    the luminaire's highest vertex) with grid steps `steps` in metres."""
    heights = _camera_height(camera_height, frame.normal_camera.shape[0])
    if heights is not None:
        return vp4l.dh_plan(frame, luminaire, heights)
    room_height, steps = _search_range(luminaire, room_height, steps)
    return vp4l.dh_search(frame, luminaire, room_height, steps)


def vp4l_algorithm(
    frame: CameraFrameLuminaire, luminaire: Luminaire, *, camera_height=None, room_height=None, steps=DEFAULT_STEPS
) -> vp4l.Estimate:
    """Algorithm 1: the basic algorithm when the luminaire is level (line 11), else V-P4L-DH."""
    if luminaire.is_level:
        if room_height is not None or tuple(steps) != DEFAULT_STEPS:
            _search_range(luminaire, room_height, steps)
        return vp4l_basic(frame, luminaire, camera_height=camera_height)
    return vp4l_dh(frame, luminaire, camera_height=camera_height, room_height=room_height, steps=steps)


SOLVERS = {
    "vp4l": vp4l_algorithm,
    "vp4l-basic": vp4l_basic,
    "vp4l-dh": vp4l_dh,
}
