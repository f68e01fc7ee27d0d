import numpy as np
import pytest

from roadreg.errors import PoseError
from roadreg.pose import (
    Pose, compose, invert, matrix_from_quat_wxyz, matrix_from_rpy, mean_pose, quat_wxyz_from_matrix,
    rotation_angle_deg, rpy_from_matrix, se3_exp, se3_log, so3_exp, so3_log, transform_points,
)


def random_rotation(rng):
    return so3_exp(rng.normal(size=3) * 1.5)


def test_so3_exp_log_round_trip_including_near_zero_and_near_pi(rng):
    vecs = [rng.normal(size=3) for _ in range(20)] + [np.array([1e-10, 0, 0]), np.array([0, 0, np.pi - 1e-9]),
                                                       np.array([np.pi, 0, 0]) * (1 - 1e-8)]
    for phi in vecs:
        if np.linalg.norm(phi) > np.pi:
            phi = phi / np.linalg.norm(phi) * 3.0
        R = so3_exp(phi)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.allclose(so3_exp(so3_log(R)), R, atol=1e-9)  # rotation recovered to float64 rounding


def test_so3_exp_matches_known_rotation():
    R = so3_exp([0, 0, np.pi / 2])
    assert np.allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


def test_se3_exp_log_round_trip(rng):
    for _ in range(20):
        xi = np.concatenate([rng.normal(size=3) * 10, rng.normal(size=3)])
        xi[3:] *= min(1.0, 3.0 / np.linalg.norm(xi[3:]))
        assert np.allclose(se3_log(se3_exp(xi)), xi, atol=1e-9)


def test_se3_exp_is_matrix_exponential():
    from scipy.linalg import expm

    xi = np.array([0.3, -1.2, 2.0, 0.1, 0.4, -0.2])
    M = np.zeros((4, 4))
    M[:3, :3] = [[0, -xi[5], xi[4]], [xi[5], 0, -xi[3]], [-xi[4], xi[3], 0]]
    M[:3, 3] = xi[:3]
    assert np.allclose(se3_exp(xi), expm(M), atol=1e-12)


def test_inverse_compose_and_transform(rng):
    T = np.eye(4)
    T[:3, :3] = random_rotation(rng)
    T[:3, 3] = rng.normal(size=3) * 100
    assert np.allclose(compose(T, invert(T)), np.eye(4), atol=1e-12)
    P = rng.normal(size=(10, 3)) * 50
    assert np.allclose(transform_points(invert(T), transform_points(T, P)), P, atol=1e-9)


def test_quaternion_round_trip_and_convention(rng):
    q = quat_wxyz_from_matrix(so3_exp([0, 0, np.pi / 2]))
    assert np.allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)
    for _ in range(50):
        R = random_rotation(rng)
        q = quat_wxyz_from_matrix(R)
        assert q[0] >= 0 and np.isclose(np.linalg.norm(q), 1)
        assert np.allclose(matrix_from_quat_wxyz(q), R, atol=1e-12)


def test_rpy_round_trip(rng):
    for _ in range(30):
        r, p, y = rng.uniform(-np.pi, np.pi), rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)
        assert np.allclose(rpy_from_matrix(matrix_from_rpy(r, p, y)), (r, p, y), atol=1e-12)


def test_rotation_angle_deg():
    assert np.isclose(rotation_angle_deg(so3_exp([0, 0.1, 0]), np.eye(3)), np.degrees(0.1))
    assert np.isclose(rotation_angle_deg(so3_exp([0, 0, 3.0]), np.eye(3)), np.degrees(3.0))
    assert np.isclose(rotation_angle_deg(so3_exp([1e-7, 0, 0]), np.eye(3)), np.degrees(1e-7), rtol=1e-6)
    assert rotation_angle_deg(np.eye(3), np.eye(3)) == 0.0


def test_rotation_angle_of_a_matrix_orthonormal_to_5e_7(rng):
    """hku-mlcc's ground truth is orthonormal to 5e-7; arccos of the trace read it as 0.056 deg from itself."""
    R = random_rotation(rng) * (1 - 5e-7)
    assert rotation_angle_deg(R, R) < 1e-4
    assert np.isclose(rotation_angle_deg(so3_exp([0, 0.003, 0]) @ R, R), np.degrees(0.003), rtol=1e-3)


def test_mean_pose_of_symmetric_turns_and_offsets(rng):
    base = Pose.from_Rt(random_rotation(rng), rng.normal(size=3))
    axis = rng.normal(size=3)
    axis *= np.radians(0.5) / np.linalg.norm(axis)
    offset = np.array([0.2, -0.1, 0.05])
    turned = [Pose.from_Rt(so3_exp(s * axis) @ base.R, -(so3_exp(s * axis) @ base.R) @ (base.centre_world + s * offset))
              for s in (1, -1)]
    mean = mean_pose(turned)
    assert mean.rotation_error_deg(base) < 1e-9 and mean.centre_error_m(base) < 1e-12
    assert np.isclose(mean_pose(turned[:1]).rotation_error_deg(turned[0]), 0.0, atol=1e-9)


def test_pose_replaces_a_nearly_orthonormal_rotation_keeping_the_centre(rng):
    R = random_rotation(rng)
    centre = np.array([3.0, -2.0, 1.5])
    T = np.eye(4)
    T[:3, :3] = R + 3e-6 * rng.normal(size=(3, 3))
    T[:3, 3] = -T[:3, :3] @ centre
    pose = Pose(T)
    assert np.abs(pose.R.T @ pose.R - np.eye(3)).max() < 1e-14
    assert np.abs(pose.R - R).max() < 2e-5
    assert np.allclose(pose.centre_world, centre, atol=1e-12)
    exact = np.eye(4)
    exact[:3, :3] = R
    assert np.array_equal(Pose(exact).T_cam_from_world, exact)


def test_pose_from_heading_looks_where_it_says():
    centre = np.array([692571.93, 5339110.80, 12.0])
    pose = Pose.from_heading(centre, yaw_deg=90.0, pitch_down_deg=20.0)
    assert np.allclose(pose.centre_world, centre, atol=1e-8)
    # The optical axis points along +y (yaw 90) and 20 deg down.
    forward_world = pose.R.T @ np.array([0.0, 0.0, 1.0])
    assert np.allclose(forward_world, [0, np.cos(np.radians(20)), -np.sin(np.radians(20))], atol=1e-12)
    # Image "down" (camera +y) has a negative world z component: no roll, camera upright.
    down_world = pose.R.T @ np.array([0.0, 1.0, 0.0])
    assert down_world[2] < -0.9
    assert np.allclose(pose.heading(), (90.0, 20.0, 0.0), atol=1e-9)
    rolled = Pose.from_heading(centre, 30.0, 10.0, 0.7)
    assert np.allclose(rolled.heading(), (30.0, 10.0, 0.7), atol=1e-9)


def test_pose_rvec_tvec_round_trip_and_reprojection(rng):
    import cv2

    K = np.array([[1000.0, 0, 640], [0, 1000.0, 512], [0, 0, 1]])
    pose = Pose.from_heading([5.0, -3.0, 8.0], 33.0, 15.0, 0.5)
    rvec, tvec = pose.to_rvec_tvec()
    back = Pose.from_rvec_tvec(rvec, tvec)
    assert np.allclose(back.T_cam_from_world, pose.T_cam_from_world, atol=1e-12)
    # Points 5-40 m in front project the same through OpenCV and through T.
    cam = rng.uniform([-10, -5, 5], [10, 5, 40], size=(50, 3))
    world = transform_points(pose.T_world_from_cam, cam)
    uv_cv, _ = cv2.projectPoints(world, rvec, tvec, K, None)
    uv = (cam @ K.T)[:, :2] / cam[:, 2:]
    assert np.abs(uv_cv.reshape(-1, 2) - uv).max() < 1e-9


def test_pose_rejects_bad_matrices():
    T = np.eye(4)
    T[0, 0] = 2
    with pytest.raises(PoseError, match="not a proper rotation"):
        Pose(T)
    with pytest.raises(PoseError, match="4x4"):
        Pose(np.eye(3))
    T = np.eye(4)
    T[3, 0] = 1
    with pytest.raises(PoseError, match="last row"):
        Pose(T)
    T = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(PoseError, match="det"):
        Pose(T)
    T = np.eye(4)
    T[1, 1] = np.nan
    with pytest.raises(PoseError, match=r"must be finite, got \[\[1.0, 0.0, 0.0\], \[0.0, nan"):
        Pose(T)
