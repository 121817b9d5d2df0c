import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import vlcpose
from vlcpose import rotation as rot

angles = st.tuples(
    st.floats(-np.pi, np.pi), st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3), st.floats(-np.pi, np.pi)
)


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
