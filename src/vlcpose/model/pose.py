"""Camera pose in the world: `Pose(rotation, position)`, world_from_camera, one scene or a batch."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import as_float_array, finite
from ..errors import PoseError, ShapeError
from . import rotation as rot

_ORTHONORMAL_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Pose:
    """Camera pose: `Pw = rotation @ Pc + position` (eq. (2)).

    rotation: (3, 3) or (N, 3, 3) float, world_from_camera (the paper's R_c^w).
    position: (3,) or (N, 3) float, metres, the camera centre in the world (t_c^w).
    A batch pose holds N poses; `pose[i]` is one of them. A NaN pose (both arrays NaN) is the
    value the solvers give a scene that has no pose; its result's `.ok` is false.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> pose = vlcpose.Pose(np.eye(3), np.array([1.0, 2.0, 0.5]))  # rotation (3, 3), position (3,)
    >>> pose.position.tolist(), pose.quaternion().tolist()  # (x, y, z, w) as ROS writes it
    ([1.0, 2.0, 0.5], [0.0, 0.0, 0.0, 1.0])
    """

    rotation: np.ndarray
    position: np.ndarray

    def __post_init__(self):
        rotation = as_float_array(self.rotation, "rotation")
        position = as_float_array(self.position, "position")
        single = rotation.shape == (3, 3) and position.shape == (3,)
        batch = rotation.ndim == 3 and rotation.shape[1:] == (3, 3) and position.shape == (rotation.shape[0], 3)
        if not (single or batch):
            raise ShapeError(
                f"rotation and position must have shapes (3, 3) and (3,), or (N, 3, 3) and (N, 3);"
                f" got {rotation.shape} and {position.shape}"
            )
        absent = np.isnan(rotation).all(axis=(-1, -2)) & np.isnan(position).all(axis=-1)
        present = ~absent
        finite(rotation[present], "rotation")
        finite(position[present], "position")
        r = rotation[present]
        error = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(initial=0.0)
        if error > _ORTHONORMAL_TOLERANCE or np.any(np.linalg.det(r) <= 0):
            raise PoseError(
                f"rotation must be a proper rotation matrix (orthonormal within {_ORTHONORMAL_TOLERANCE}"
                f" and det +1); worst |R^T R - I| is {error:.3g}"
            )
        rotation.setflags(write=False)
        position.setflags(write=False)
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "position", position)

    @classmethod
    def _trusted(cls, rotation: np.ndarray, position: np.ndarray, read_only: bool = False) -> Pose:
        """A pose from the solvers, whose rotations are orthonormal by construction (or NaN);
        `read_only`: the arrays are read-only already."""
        pose = object.__new__(cls)
        if not read_only:
            rotation.setflags(write=False)
            position.setflags(write=False)
        fields = pose.__dict__
        fields["rotation"], fields["position"] = rotation, position
        return pose

    @classmethod
    def from_euler(cls, phi, theta, psi, position) -> Pose:
        """From the paper's Euler angles (radians), R = Rz(psi) @ Ry(theta) @ Rx(phi), eq. (16)."""
        return cls(rot.from_euler(phi, theta, psi), position)

    @classmethod
    def from_opencv(cls, rvec, tvec) -> Pose:
        """From OpenCV's solvePnP output: `rvec`, `tvec` map world to camera, Pc = R(rvec) Pw + tvec.

        rvec, tvec: (3,), (3, 1) or (N, 3).
        """
        rvec, tvec = (_vector3(v, n) for v, n in ((rvec, "rvec"), (tvec, "tvec")))
        if rvec.shape != tvec.shape:
            raise ShapeError(f"rvec and tvec must have the same shape, got {rvec.shape} and {tvec.shape}")
        camera_from_world = rot.from_rotvec(rvec)
        world_from_camera = np.swapaxes(camera_from_world, -1, -2)
        return cls(world_from_camera, -(world_from_camera @ tvec[..., None])[..., 0])

    def to_opencv(self) -> tuple[np.ndarray, np.ndarray]:
        """OpenCV's (rvec, tvec), world to camera: shapes (3,) each, or (N, 3) for a batch."""
        camera_from_world = np.swapaxes(self.rotation, -1, -2)
        tvec = -(camera_from_world @ self.position[..., None])[..., 0]
        return rot.to_rotvec(camera_from_world), tvec

    def euler(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | tuple[float, float, float]:
        """(phi, theta, psi) in radians with rotation = Rz(psi) @ Ry(theta) @ Rx(phi), eqs. (13)-(16):
        three floats, or three (N,) arrays for a batch."""
        phi, theta, psi = rot.to_euler(self.rotation)
        return (phi, theta, psi) if self.is_batch else (float(phi), float(theta), float(psi))

    def quaternion(self) -> np.ndarray:
        """`rotation` (world_from_camera) as the unit quaternion (x, y, z, w), Hamilton's
        convention, scalar last (ROS's geometry_msgs/Quaternion, scipy's as_quat): (4,), or
        (N, 4) for a batch; w >= 0, of the two quaternions of a rotation. NaN for a NaN pose.
        Taken from the largest of the four squared components (Shepperd's method), accurate for
        any rotation, half turns included."""
        q = rot.to_quaternion(self.rotation)
        return np.concatenate((q[..., 1:], q[..., :1]), axis=-1)

    def world_to_camera(self, points_world) -> np.ndarray:
        """Camera-frame coordinates of world points.

        points_world: (K, 3), or (N, K, 3) for a batch pose. Returns the same shape.
        """
        points = as_float_array(points_world, "points_world")
        offset = points - self.position[..., None, :]
        return offset @ self.rotation

    @property
    def is_batch(self) -> bool:
        return self.rotation.ndim == 3

    def __len__(self) -> int:
        if not self.is_batch:
            raise TypeError("a single pose has no length")
        return self.rotation.shape[0]

    def __getitem__(self, index) -> Pose:
        if not self.is_batch:
            raise TypeError("a single pose cannot be indexed")
        return Pose._trusted(self.rotation[index], self.position[index])

    def __repr__(self) -> str:
        if self.is_batch:
            return f"Pose(batch of {len(self)})"
        phi, theta, psi = np.degrees(self.euler())
        x, y, z = self.position
        return (
            f"Pose(position=({x:.4f}, {y:.4f}, {z:.4f}) m,"
            f" euler(phi, theta, psi)=({phi:.3f}, {theta:.3f}, {psi:.3f}) deg)"
        )


def _vector3(value, name: str) -> np.ndarray:
    array = as_float_array(value, name)
    if array.shape == (3, 1):
        array = array[:, 0]
    if array.shape[-1:] != (3,) or array.ndim > 2:
        raise ShapeError(f"{name} must have shape (3,), (3, 1) or (N, 3), got {array.shape}")
    return finite(array, name)
