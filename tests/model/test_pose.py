import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import vlcpose
from vlcpose.model import rotation as rot

angles = st.tuples(st.floats(-np.pi, np.pi), st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3), st.floats(-np.pi, np.pi))


@given(angles)
def test_euler_round_trip(euler):
    phi, theta, psi = euler
    pose = vlcpose.Pose.from_euler(phi, theta, psi, np.zeros(3))
    np.testing.assert_allclose(rot.from_euler(*pose.euler()), pose.rotation, atol=1e-12)
    assert pose.euler()[1] == pytest.approx(theta, abs=1e-9)


def test_euler_matches_equations_13_to_16():
    phi, theta, psi = 0.3, -0.2, 1.1
    c, s = np.cos, np.sin
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(rot.from_euler(phi, theta, psi), rz @ ry @ rx, atol=1e-15)


@given(st.integers(0, 2**31 - 1))
def test_opencv_converters_agree_with_rodrigues(seed):
    rng = np.random.default_rng(seed)
    rvec = rng.normal(size=3)
    rvec *= rng.uniform(0, np.pi) / np.linalg.norm(rvec)
    tvec = rng.normal(size=3)
    pose = vlcpose.Pose.from_opencv(rvec, tvec)
    camera_from_world, _ = cv2.Rodrigues(rvec)
    np.testing.assert_allclose(pose.rotation, camera_from_world.T, atol=1e-12)
    np.testing.assert_allclose(pose.position, -camera_from_world.T @ tvec, atol=1e-12)
    rvec_back, tvec_back = pose.to_opencv()
    np.testing.assert_allclose(rvec_back, rvec, atol=1e-9)
    np.testing.assert_allclose(tvec_back, tvec, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-10, 1e-5, np.pi - 1e-7, np.pi])
def test_rotation_vector_accurate_near_zero_and_pi(angle):
    axis = np.array([0.36, -0.48, 0.8])
    rotation = rot.from_rotvec(axis * angle)
    back = rot.to_rotvec(rotation)
    np.testing.assert_allclose(rot.from_rotvec(back), rotation, atol=1e-12)
    assert np.linalg.norm(back) == pytest.approx(angle, abs=1e-9)


def test_pose_maps_camera_to_world_as_equation_2():
    pose = vlcpose.Pose.from_euler(0.1, 0.2, 0.3, [1.0, 2.0, 0.5])
    points_world = np.array([[2.0, 2.0, 3.0], [1.0, 3.0, 3.0]])
    points_camera = pose.world_to_camera(points_world)
    np.testing.assert_allclose(points_camera @ pose.rotation.T + pose.position, points_world, atol=1e-14)


def test_batch_pose_indexes_and_rejects_non_rotations():
    rotations = rot.from_euler(np.zeros(3), np.zeros(3), np.array([0.0, 1.0, 2.0]))
    batch = vlcpose.Pose(rotations, np.zeros((3, 3)))
    assert len(batch) == 3 and batch.is_batch
    np.testing.assert_array_equal(batch[1].rotation, rotations[1])
    with pytest.raises(vlcpose.PoseError, match="rotation"):
        vlcpose.Pose(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(vlcpose.PoseError):
        vlcpose.Pose(2 * np.eye(3), np.zeros(3))
    with pytest.raises(vlcpose.ShapeError, match="shapes"):
        vlcpose.Pose(np.eye(3), np.zeros(2))


def _hamilton_matrix(q) -> np.ndarray:
    """The rotation of unit quaternions (..., 4) = (x, y, z, w), Hamilton's product:
    R = (w^2 - v.v) I + 2 v v^T + 2 w [v]x."""
    v, w = q[..., :3], q[..., 3]
    eye = np.broadcast_to(np.eye(3), v.shape[:-1] + (3, 3))
    return (
        (w**2 - np.sum(v * v, axis=-1))[..., None, None] * eye
        + 2 * v[..., :, None] * v[..., None, :]
        + 2 * w[..., None, None] * rot.cross_matrix(v)
    )


def _check_quaternions(rotations):
    from scipy.spatial.transform import Rotation

    q = vlcpose.Pose(rotations, np.zeros(rotations.shape[:-2] + (3,))).quaternion()
    assert q.shape == rotations.shape[:-2] + (4,)
    assert np.all(q[..., 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(_hamilton_matrix(q), rotations, atol=1e-12)
    theirs = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_quat().reshape(q.shape)
    sign = np.where(np.sum(q * theirs, axis=-1) < 0, -1.0, 1.0)[..., None]
    np.testing.assert_allclose(q, sign * theirs, atol=1e-12)


@given(st.integers(0, 2**31 - 1))
def test_quaternion_reproduces_random_rotations_as_scipy_does(seed):
    rng = np.random.default_rng(seed)
    unit = rng.normal(size=(64, 4))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    rotations = _hamilton_matrix(unit)
    _check_quaternions(rotations)
    _check_quaternions(rotations[5])
    single = vlcpose.Pose(rotations[5], np.zeros(3)).quaternion()
    np.testing.assert_array_equal(single, vlcpose.Pose(rotations, np.zeros((64, 3))).quaternion()[5])


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-6, 1.0, np.pi / 2, np.pi - 1e-6, np.pi - 1e-9, np.pi - 1e-12, np.pi])
def test_quaternion_is_accurate_near_no_turn_and_a_half_turn(angle):
    axes = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.36, -0.48, 0.8], [-0.6, 0.0, -0.8], [1e-9, 0.6, -0.8]])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rotations = rot.from_rotvec(axes * angle)
    _check_quaternions(rotations)
    q = vlcpose.Pose(rotations, np.zeros((6, 3))).quaternion()
    np.testing.assert_allclose(q[:, 3], np.cos(angle / 2), atol=1e-12)


def test_quaternion_is_hamilton_scalar_last_and_nan_for_no_pose():
    quarter_about_z = rot.rot_z(np.pi / 2)
    np.testing.assert_allclose(
        vlcpose.Pose(quarter_about_z, np.zeros(3)).quaternion(), [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-15
    )
    batch = vlcpose.Pose(np.stack((np.eye(3), np.full((3, 3), np.nan))), np.array([[0.0, 0, 0], [np.nan] * 3]))
    q = batch.quaternion()
    np.testing.assert_array_equal(q[0], [0, 0, 0, 1])
    assert np.isnan(q[1]).all()


def _result(pose, covariance):
    """A PoseResult with the given pose and covariance (the rest does not matter here)."""
    shape = () if covariance is None or covariance.ndim == 2 else covariance.shape[:1]
    return vlcpose.PoseResult(
        pose, np.zeros(shape), np.ones(shape, bool), np.full(shape, "ok"), "ml", np.zeros(shape + (4, 2)), covariance
    )


def test_ros_covariance_puts_position_first_then_rotation():
    # Distinct known blocks: rotation A, rotation-position B, position C.
    a = np.arange(9.0).reshape(3, 3) + 100
    b = np.arange(9.0).reshape(3, 3) + 200
    c = np.arange(9.0).reshape(3, 3) + 300
    covariance = np.block([[a, b], [b.T, c]])
    pose = vlcpose.Pose(np.eye(3), np.zeros(3))
    ros = _result(pose, covariance).ros_covariance()
    np.testing.assert_array_equal(ros, np.block([[c, b.T], [b, a]]))
    batch = np.stack((covariance, covariance + 1000))
    ros_batch = _result(vlcpose.Pose(np.stack((np.eye(3),) * 2), np.zeros((2, 3))), batch).ros_covariance()
    assert ros_batch.shape == (2, 6, 6)
    np.testing.assert_array_equal(ros_batch[1], np.block([[c, b.T], [b, a]]) + 1000)
    assert _result(pose, None).ros_covariance() is None


def test_world_frame_rotations_drawn_from_the_ros_covariance_give_back_ours():
    """ROS's rotation parameters are small rotations about the world's fixed X, Y and Z axes.
    Perturb a pose that way with samples of ros_covariance(), measure the perturbation as
    vlcpose's covariance does (omega = rotvec(R @ R_true^T), then the position), and its sample
    covariance is `covariance` again, within the Monte Carlo error."""
    rng = np.random.default_rng(2027)
    truth = vlcpose.Pose.from_euler(0.7, -0.4, 2.1, [2.6, 2.2, 0.4])  # far from identity: frames differ
    root = np.tril(rng.normal(size=(6, 6))) * np.array([0.01] * 3 + [0.02] * 3)[:, None]
    covariance = root @ root.T
    ros = _result(truth, covariance).ros_covariance()
    n = 200_000
    samples = rng.multivariate_normal(np.zeros(6), ros, size=n)
    about_x, about_y, about_z = samples[:, 3], samples[:, 4], samples[:, 5]
    rotations = rot.rot_z(about_z) @ rot.rot_y(about_y) @ rot.rot_x(about_x) @ truth.rotation
    omega = rot.to_rotvec(rotations @ truth.rotation.T)
    errors = np.column_stack((omega, samples[:, :3]))
    sample_covariance = errors.T @ errors / n
    # The standard error of a Gaussian sample covariance, entry by entry.
    scale = np.sqrt((np.outer(np.diag(covariance), np.diag(covariance)) + covariance**2) / n)
    assert np.all(np.abs(sample_covariance - covariance) < 4.5 * scale)
    # Read as rotations about the camera's axes instead, the same samples would not give it back.
    body = np.column_stack((omega @ truth.rotation, samples[:, :3]))
    assert not np.all(np.abs(body.T @ body / n - covariance) < 4.5 * scale)
