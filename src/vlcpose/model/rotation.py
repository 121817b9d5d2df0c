"""Rotation matrices, the paper's Euler angles and rotation vectors, all vectorised over leading axes."""

import numpy as np


def rot_x(phi) -> np.ndarray:
    """Eq. (13): rotation by `phi` about X, (...,) -> (..., 3, 3)."""
    c, s = np.cos(phi), np.sin(phi)
    one, zero = np.ones_like(c), np.zeros_like(c)
    return np.stack((one, zero, zero, zero, c, -s, zero, s, c), axis=-1).reshape(np.shape(c) + (3, 3))


def rot_y(theta) -> np.ndarray:
    """Eq. (14): rotation by `theta` about Y, (...,) -> (..., 3, 3)."""
    c, s = np.cos(theta), np.sin(theta)
    one, zero = np.ones_like(c), np.zeros_like(c)
    return np.stack((c, zero, s, zero, one, zero, -s, zero, c), axis=-1).reshape(np.shape(c) + (3, 3))


def rot_z(psi) -> np.ndarray:
    """Eq. (15): rotation by `psi` about Z, (...,) -> (..., 3, 3)."""
    c, s = np.cos(psi), np.sin(psi)
    one, zero = np.ones_like(c), np.zeros_like(c)
    return np.stack((c, -s, zero, s, c, zero, zero, zero, one), axis=-1).reshape(np.shape(c) + (3, 3))


def from_euler(phi, theta, psi) -> np.ndarray:
    """Eq. (16): R = Rz(psi) @ Ry(theta) @ Rx(phi), (...,) x3 -> (..., 3, 3)."""
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi)


def to_euler(rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`from_euler`: (..., 3, 3) -> (phi, theta, psi), each (...,).

    theta is in [-pi/2, pi/2], phi and psi in (-pi, pi]. At gimbal lock (|theta| = pi/2) only
    psi - phi (or psi + phi) is defined, and phi = 0 is returned.
    """
    r = np.asarray(rotation, dtype=float)
    cos_theta = np.hypot(r[..., 2, 1], r[..., 2, 2])
    theta = np.arctan2(-r[..., 2, 0], cos_theta)
    locked = cos_theta < 1e-12
    phi = np.where(locked, 0.0, np.arctan2(r[..., 2, 1], r[..., 2, 2]))
    psi = np.where(locked, np.arctan2(-r[..., 0, 1], r[..., 1, 1]), np.arctan2(r[..., 1, 0], r[..., 0, 0]))
    return phi, theta, psi


def from_rotvec(rotvec) -> np.ndarray:
    """Rodrigues' formula: rotation vectors (..., 3), radians, -> (..., 3, 3)."""
    v = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(v, axis=-1)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    # Series for sin(a)/a and (1 - cos a)/a^2 keep full precision near a = 0.
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(angle) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(angle)) / safe**2)
    k = cross_matrix(v)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def to_rotvec(rotation) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> rotation vectors (..., 3), angle in [0, pi].

    Goes through the unit quaternion (largest-component branch), which stays accurate near
    angle 0 and angle pi where the arccos of the trace does not.
    """
    q = to_quaternion(rotation)
    w, xyz = q[..., 0], q[..., 1:]
    norm = np.linalg.norm(xyz, axis=-1)
    angle = 2.0 * np.arctan2(norm, w)
    scale = np.where(norm < 1e-12, 2.0, angle / np.where(norm < 1e-12, 1.0, norm))
    return xyz * scale[..., None]


def to_quaternion(rotation) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (w, x, y, z) with w >= 0."""
    r = np.asarray(rotation, dtype=float)
    r00, r11, r22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    candidates = np.stack(
        (
            np.stack(
                (
                    1 + r00 + r11 + r22,
                    r[..., 2, 1] - r[..., 1, 2],
                    r[..., 0, 2] - r[..., 2, 0],
                    r[..., 1, 0] - r[..., 0, 1],
                ),
                -1,
            ),
            np.stack(
                (
                    r[..., 2, 1] - r[..., 1, 2],
                    1 + r00 - r11 - r22,
                    r[..., 0, 1] + r[..., 1, 0],
                    r[..., 0, 2] + r[..., 2, 0],
                ),
                -1,
            ),
            np.stack(
                (
                    r[..., 0, 2] - r[..., 2, 0],
                    r[..., 0, 1] + r[..., 1, 0],
                    1 - r00 + r11 - r22,
                    r[..., 1, 2] + r[..., 2, 1],
                ),
                -1,
            ),
            np.stack(
                (
                    r[..., 1, 0] - r[..., 0, 1],
                    r[..., 0, 2] + r[..., 2, 0],
                    r[..., 1, 2] + r[..., 2, 1],
                    1 - r00 - r11 + r22,
                ),
                -1,
            ),
        ),
        axis=-2,
    )
    # Row k of `candidates` is 4 q_k q; the row with the largest diagonal entry divides safely.
    diagonal = np.stack((1 + r00 + r11 + r22, 1 + r00 - r11 - r22, 1 - r00 + r11 - r22, 1 - r00 - r11 + r22), -1)
    best = np.argmax(diagonal, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def cross_matrix(v) -> np.ndarray:
    """Skew-symmetric matrices [v]x with [v]x @ u = v x u, (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = np.zeros_like(x)
    return np.stack((zero, -z, y, z, zero, -x, -y, x, zero), axis=-1).reshape(v.shape[:-1] + (3, 3))


def angle_between(rotation_a, rotation_b) -> np.ndarray:
    """Geodesic angle in radians between rotations, (..., 3, 3) x2 -> (...,)."""
    relative = np.swapaxes(rotation_a, -1, -2) @ rotation_b
    return np.linalg.norm(to_rotvec(relative), axis=-1)
