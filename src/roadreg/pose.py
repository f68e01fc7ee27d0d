"""Rigid transforms (SE(3)) in float64 and the `Pose` of a camera.

Conventions (see docs/conventions.md): a pose is `T_cam_from_world`, X_cam =
T @ X_world, camera axes OpenCV (x right, y down, z forward). Tangent vectors
are ordered xi = (rho, phi): translation part first, rotation part second.
Perturbations are applied on the left, T <- exp(xi) @ T. Quaternions are
(w, x, y, z) unless a function says otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadreg.errors import PoseError

_EPS = 1e-12


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric (3, 3) matrix of a (3,) vector: hat(a) @ b == cross(a, b)."""
    x, y, z = np.asarray(v, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def so3_exp(phi: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of an axis-angle vector phi (3,) in radians."""
    phi = np.asarray(phi, dtype=np.float64)
    theta = float(np.linalg.norm(phi))
    K = hat(phi)
    if theta < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * K @ K


def so3_log(R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (3,) of a rotation matrix, angle in [0, pi]."""
    R = np.asarray(R, dtype=np.float64)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    sin_theta = 0.5 * float(np.linalg.norm(w))
    theta = float(np.arctan2(sin_theta, (np.trace(R) - 1.0) / 2.0))  # atan2 keeps precision at 0 and pi
    if theta < 1e-8:
        return 0.5 * w
    if sin_theta > 1e-4:
        return theta * w / (2.0 * sin_theta)
    # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
    M = (R + np.eye(3)) / 2.0
    axis = M[:, int(np.argmax(np.diag(M)))]
    axis = axis / np.linalg.norm(axis)
    if np.dot(axis, w) < 0:
        axis = -axis
    return theta * axis


def _so3_left_jacobian(phi: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(phi))
    K = hat(phi)
    if theta < 1e-8:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return (
        np.eye(3)
        + (1.0 - np.cos(theta)) / theta**2 * K
        + (theta - np.sin(theta)) / theta**3 * K @ K
    )


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """4x4 transform of a tangent vector xi = (rho, phi) (6,)."""
    xi = np.asarray(xi, dtype=np.float64).reshape(6)
    T = np.eye(4)
    T[:3, :3] = so3_exp(xi[3:])
    T[:3, 3] = _so3_left_jacobian(xi[3:]) @ xi[:3]
    return T


def se3_log(T: np.ndarray) -> np.ndarray:
    """Tangent vector xi = (rho, phi) (6,) of a 4x4 rigid transform."""
    T = np.asarray(T, dtype=np.float64)
    phi = so3_log(T[:3, :3])
    rho = np.linalg.solve(_so3_left_jacobian(phi), T[:3, 3])
    return np.concatenate([rho, phi])


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (deg) of R_a @ R_b^T, the rotation taking b to a.

    From its sine and cosine together: arccos of the trace alone reads a matrix that is orthonormal to
    5e-7 (ground truth written with six to eight digits) as 0.06 deg away from itself."""
    R = np.asarray(R_a, dtype=np.float64) @ np.asarray(R_b, dtype=np.float64).T
    sine = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.degrees(np.arctan2(sine, (np.trace(R) - 1.0) / 2.0)))


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) nearest to R in the Frobenius norm (R must have det > 0)."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=np.float64))
    return U @ Vt


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], _EPS))
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q, dtype=np.float64)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def matrix_from_quat_wxyz(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z); normalised first."""
    q = np.asarray(q, dtype=np.float64).reshape(4)
    n = np.linalg.norm(q)
    if n < _EPS:
        raise PoseError("quaternion has zero norm")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) @ Ry(pitch) @ Rx(roll) (angles in radians, intrinsic z-y'-x'')."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians with R = Rz(yaw) Ry(pitch) Rx(roll); pitch in [-pi/2, pi/2]."""
    R = np.asarray(R, dtype=np.float64)
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    return roll, pitch, yaw


# Camera axes (x right, y down, z forward) expressed in a body frame whose x is
# forward, y left and z up: the camera at yaw = pitch = roll = 0 looks along +x.
_R_BODY_FROM_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def check_rotation(R: np.ndarray, tol: float = 1e-6, what: str = "rotation") -> np.ndarray:
    """Return R as float64 (3, 3), raising PoseError unless it is orthonormal with det +1."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise PoseError(f"{what} must be a 3x3 matrix, got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise PoseError(f"{what} must be finite, got {R.tolist()}")
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > tol or np.linalg.det(R) < 0:
        raise PoseError(f"{what} is not a proper rotation (|R^T R - I| = {err:.2e}, det = {np.linalg.det(R):.3f})")
    return R


@dataclass(frozen=True)
class Pose:
    """A camera pose as `T_cam_from_world` (4x4 float64): X_cam = T @ X_world.

    A rotation within 1e-5 of orthonormal is replaced by the nearest rotation, the camera centre kept."""

    T_cam_from_world: np.ndarray

    def __post_init__(self) -> None:
        T = np.asarray(self.T_cam_from_world, dtype=np.float64)
        if T.shape != (4, 4):
            raise PoseError(f"T_cam_from_world must be 4x4, got shape {T.shape}")
        if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
            raise PoseError(f"last row of T_cam_from_world must be [0, 0, 0, 1], got {T[3].tolist()}")
        R = check_rotation(T[:3, :3], tol=1e-5, what="rotation of T_cam_from_world")
        T = T.copy()
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-12:
            # files hold a few digits; refinement composes on T and its convergence tests measure 0.002 deg
            centre = -np.linalg.solve(R, T[:3, 3])
            T[:3, :3] = nearest_rotation(R)
            T[:3, 3] = -T[:3, :3] @ centre
        T.setflags(write=False)
        object.__setattr__(self, "T_cam_from_world", T)

    @property
    def R(self) -> np.ndarray:
        """Rotation (3, 3) world -> camera."""
        return self.T_cam_from_world[:3, :3]

    @property
    def t(self) -> np.ndarray:
        """Translation (3,) world -> camera."""
        return self.T_cam_from_world[:3, 3]

    @property
    def T_world_from_cam(self) -> np.ndarray:
        """The inverse transform, camera -> world (4x4)."""
        return invert(self.T_cam_from_world)

    @property
    def centre_world(self) -> np.ndarray:
        """Camera centre (3,) in world coordinates, -R^T t."""
        return -self.R.T @ self.t

    def perturbed(self, xi: np.ndarray) -> "Pose":
        """Left perturbation exp(xi) @ T with xi = (rho, phi) in the camera frame."""
        return Pose(se3_exp(xi) @ self.T_cam_from_world)

    def to_rvec_tvec(self) -> tuple[np.ndarray, np.ndarray]:
        """OpenCV (rvec, tvec), both (3,), of T_cam_from_world."""
        return so3_log(self.R), self.t.copy()

    @classmethod
    def from_rvec_tvec(cls, rvec: np.ndarray, tvec: np.ndarray) -> "Pose":
        """Pose from OpenCV's solvePnP output (world -> camera)."""
        T = np.eye(4)
        T[:3, :3] = so3_exp(np.asarray(rvec, dtype=np.float64).reshape(3))
        T[:3, 3] = np.asarray(tvec, dtype=np.float64).reshape(3)
        return cls(T)

    @classmethod
    def from_Rt(cls, R: np.ndarray, t: np.ndarray) -> "Pose":
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
        return cls(T)

    @classmethod
    def from_heading(
        cls,
        centre_world: np.ndarray,
        yaw_deg: float,
        pitch_down_deg: float = 0.0,
        roll_deg: float = 0.0,
        up_world: np.ndarray = (0.0, 0.0, 1.0),
    ) -> "Pose":
        """A camera at `centre_world` looking along heading `yaw_deg` (0 = world +x,
        counter-clockwise about `up_world`), tilted down by `pitch_down_deg`, rolled
        clockwise by `roll_deg` about its optical axis."""
        R_world_from_body = _frame_with_up(np.asarray(up_world, dtype=np.float64))
        R_body = matrix_from_rpy(np.radians(roll_deg), np.radians(pitch_down_deg), np.radians(yaw_deg))
        R_world_from_cam = R_world_from_body @ R_body @ _R_BODY_FROM_CAM
        R = R_world_from_cam.T
        return cls.from_Rt(R, -R @ np.asarray(centre_world, dtype=np.float64))

    def heading(self, up_world: np.ndarray = (0.0, 0.0, 1.0)) -> tuple[float, float, float]:
        """(yaw_deg, pitch_down_deg, roll_deg), the inverse of `from_heading`."""
        R_world_from_body = _frame_with_up(np.asarray(up_world, dtype=np.float64))
        R_body = R_world_from_body.T @ self.R.T @ _R_BODY_FROM_CAM.T
        roll, pitch, yaw = rpy_from_matrix(R_body)
        return float(np.degrees(yaw)), float(np.degrees(pitch)), float(np.degrees(roll))

    def rotation_error_deg(self, other: "Pose") -> float:
        """Angle (deg) of R_self R_other^T."""
        return rotation_angle_deg(self.R, other.R)

    def centre_error_m(self, other: "Pose") -> float:
        """Distance (m) between the two camera centres."""
        return float(np.linalg.norm(self.centre_world - other.centre_world))


def mean_pose(poses: list["Pose"]) -> "Pose":
    """The pose with the chordal mean of the rotations (the nearest rotation to their sum) and the mean of
    the camera centres (world frame) of one or more poses that lie within a few degrees of each other."""
    R = nearest_rotation(sum(p.R for p in poses))
    centre = np.mean([p.centre_world for p in poses], axis=0)
    return Pose.from_Rt(R, -R @ centre)


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid transform."""
    T = np.asarray(T, dtype=np.float64)
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def compose(*transforms: np.ndarray) -> np.ndarray:
    """Product of 4x4 transforms, left to right: compose(T_a_from_b, T_b_from_c) = T_a_from_c."""
    out = np.eye(4)
    for T in transforms:
        out = out @ np.asarray(T, dtype=np.float64)
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to points (N, 3); float64 out."""
    P = np.asarray(points, dtype=np.float64)
    return P @ np.asarray(T, dtype=np.float64)[:3, :3].T + np.asarray(T, dtype=np.float64)[:3, 3]


def _frame_with_up(up: np.ndarray) -> np.ndarray:
    """A right-handed world-from-body rotation whose body z is `up` and whose body x
    is world +x projected onto the horizontal plane (world +y if x is vertical)."""
    z = up / np.linalg.norm(up)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - np.dot(ref, z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)
