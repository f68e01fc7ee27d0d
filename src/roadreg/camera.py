"""Camera intrinsics: OpenCV pinhole (4-14 distortion coefficients) and fisheye.

Pixel (0, 0) is the centre of the top-left pixel (OpenCV). Camera axes: x
right, y down, z forward. Projection and unprojection use OpenCV itself, which
is the authority the Warp kernels are tested against.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from roadreg.errors import CameraError

PINHOLE_DIST_LENGTHS = (0, 4, 5, 8, 12, 14)
MODELS = ("pinhole", "fisheye")


@dataclass(frozen=True, eq=False)
class Camera:
    """Intrinsics of one camera.

    width, height: image size in pixels.
    K: (3, 3) float64 camera matrix.
    dist: OpenCV distortion coefficients; pinhole: 0, 4, 5, 8, 12 or 14 values
        (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tau_x tau_y]]]]); fisheye: k1..k4.
    model: "pinhole" or "fisheye".
    """

    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(0))
    model: str = "pinhole"

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if self.model not in MODELS:
            raise CameraError(f"unknown camera model {self.model!r}; expected one of {', '.join(MODELS)}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CameraError(f"image size must be positive, got {self.width}x{self.height}")
        if K.shape != (3, 3):
            raise CameraError(f"K must be a 3x3 matrix, got shape {K.shape}")
        if not np.all(np.isfinite(K)):
            raise CameraError(f"K must be finite, got {K.tolist()}")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
            raise CameraError(f"K must be upper triangular with fx, fy > 0 and last row [0, 0, 1], got {K.tolist()}")
        if not np.all(np.isfinite(dist)):
            raise CameraError("distortion coefficients must be finite")
        if self.model == "pinhole" and dist.size not in PINHOLE_DIST_LENGTHS:
            raise CameraError(f"pinhole distortion takes 4, 5, 8, 12 or 14 coefficients, got {dist.size}")
        if self.model == "fisheye" and dist.size not in (0, 4):
            raise CameraError(f"fisheye distortion takes 4 coefficients (k1..k4), got {dist.size}")
        K.setflags(write=False)
        dist.setflags(write=False)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)

    # ------------------------------------------------------------------ basics
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return self.width, self.height

    @property
    def is_distorted(self) -> bool:
        return bool(np.any(self.dist != 0))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        n = max(self.dist.size, other.dist.size)
        return (
            self.size == other.size
            and self.model == other.model
            and np.array_equal(self.K, other.K)
            and np.array_equal(np.pad(self.dist, (0, n - self.dist.size)), np.pad(other.dist, (0, n - other.dist.size)))
        )

    def dist14(self) -> np.ndarray:
        """Pinhole coefficients padded to OpenCV's 14 (zeros for fisheye)."""
        out = np.zeros(14)
        if self.model == "pinhole":
            out[: self.dist.size] = self.dist
        return out

    def fisheye4(self) -> np.ndarray:
        """Fisheye coefficients k1..k4 (zeros for pinhole)."""
        out = np.zeros(4)
        if self.model == "fisheye":
            out[: self.dist.size] = self.dist
        return out

    def check_image(self, shape: tuple[int, ...], path: str | Path | None = None) -> None:
        """Raise CameraError unless an image of `shape` (H, W[, C]) has this camera's size."""
        h, w = int(shape[0]), int(shape[1])
        if (w, h) != self.size:
            where = f"{path}: " if path is not None else ""
            raise CameraError(
                f"{where}image is {w}x{h} but the camera file says {self.width}x{self.height}"
            )

    def check_invertible(self, tolerance_px: float = 0.5) -> None:
        """Raise CameraError unless the distortion brings the ray of every border pixel back onto that pixel. A
        polynomial that folds inside the image (a calibration's k3 past the radius it was fitted on, say) has no
        ray for its corners and lays points from outside the view over them."""
        if not self.is_distorted:
            return
        border = self.border_pixels()
        uv, _ = self.project(self.unproject(border))
        err = np.nan_to_num(np.linalg.norm(uv - border, axis=1), nan=np.inf)
        worst = int(np.argmax(err))
        if err[worst] > tolerance_px:
            u, v = border[worst]
            raise CameraError(f"the distortion coefficients fold inside the image: the ray found for pixel ({u:.0f}, "
                              f"{v:.0f}) projects {err[worst]:.1f} px away from it; check the calibration")

    # -------------------------------------------------------------- geometry
    def project(self, xyz_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels of camera-frame points.

        xyz_cam: (N, 3) points in the camera frame.
        Returns uv_px (N, 2) float64 and in_front (N,) bool (z > 1e-6); uv of points
        not in front is NaN.
        """
        P = np.asarray(xyz_cam, dtype=np.float64).reshape(-1, 3)
        in_front = P[:, 2] > 1e-6
        uv = np.full((P.shape[0], 2), np.nan)
        if np.any(in_front):
            obj = P[in_front].reshape(-1, 1, 3)
            zero = np.zeros(3)
            if self.model == "fisheye":
                img, _ = cv2.fisheye.projectPoints(obj, zero, zero, self.K, self.fisheye4())
            else:
                img, _ = cv2.projectPoints(obj, zero, zero, self.K, self.dist if self.dist.size else None)
            img = img.reshape(-1, 2)
            # OpenCV's projection ignores K[0, 1]; apply the skew term it leaves out.
            img[:, 0] += self.K[0, 1] * (img[:, 1] - self.cy) / self.fy
            uv[in_front] = img
        return uv, in_front

    def unproject(self, uv_px: np.ndarray) -> np.ndarray:
        """Unit rays (N, 3) in the camera frame through pixels uv_px (N, 2)."""
        uv = np.array(uv_px, dtype=np.float64).reshape(-1, 1, 2)
        uv[:, 0, 0] -= self.K[0, 1] * (uv[:, 0, 1] - self.cy) / self.fy  # undo skew, which OpenCV ignores
        if self.model == "fisheye":
            return self._fisheye_rays(uv.reshape(-1, 2))
        if self.is_distorted:
            criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
            xy = cv2.undistortPointsIter(uv, self.K, self.dist, None, None, criteria)
        else:
            xy = cv2.undistortPoints(uv, self.K, None)
        xy = xy.reshape(-1, 2)
        rays = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def _fisheye_rays(self, uv_px: np.ndarray) -> np.ndarray:
        """Unit rays (N, 3) of a fisheye's pixels (N, 2), skew removed: the angle theta off the axis solved from the
        distorted angle theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8) by Newton's method. OpenCV's
        fisheye.undistortPoints clamps theta_d at pi/2, which puts the corners of a wide fisheye on wrong rays."""
        x = (uv_px[:, 0] - self.cx) / self.fx
        y = (uv_px[:, 1] - self.cy) / self.fy
        theta_d = np.hypot(x, y)
        k1, k2, k3, k4 = self.fisheye4()
        theta = theta_d.copy()
        for _ in range(50):
            t2 = theta * theta
            residual = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d
            slope = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
            step = residual / np.where(np.abs(slope) > 1e-12, slope, 1e-12)
            theta -= step
            if np.all(np.abs(step) < 1e-15):
                break
        scale = np.where(theta_d > 1e-12, np.sin(theta) / np.maximum(theta_d, 1e-12), 1.0)
        return np.stack([x * scale, y * scale, np.cos(theta)], axis=1)

    def border_pixels(self) -> np.ndarray:
        """(2 (W + H), 2) float64 pixel centres (u, v) along the image's four edges."""
        w, h = self.width, self.height
        return np.concatenate([
            np.stack([np.arange(w), np.zeros(w)], 1), np.stack([np.arange(w), np.full(w, h - 1)], 1),
            np.stack([np.zeros(h), np.arange(h)], 1), np.stack([np.full(h, w - 1), np.arange(h)], 1),
        ]).astype(np.float64)

    def pixel_grid(self) -> np.ndarray:
        """(H, W, 2) float64 pixel-centre coordinates (u, v)."""
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        return np.stack([u, v], axis=-1)

    def ray_map(self) -> np.ndarray:
        """(H, W, 3) float32 unit rays in the camera frame, one per pixel centre."""
        rays = self.unproject(self.pixel_grid().reshape(-1, 2))
        return rays.reshape(self.height, self.width, 3).astype(np.float32)

    # --------------------------------------------------------------- derived
    def without_distortion(self) -> "Camera":
        """The same K and size with no distortion (the camera of an undistorted image)."""
        return Camera(self.width, self.height, self.K, np.zeros(0), "pinhole")

    def scaled(self, scale: float) -> "Camera":
        """The camera of the image resized by `scale` (pixel-centre convention kept)."""
        if scale <= 0:
            raise CameraError(f"scale must be positive, got {scale}")
        w = max(1, int(round(self.width * scale)))
        h = max(1, int(round(self.height * scale)))
        sx, sy = w / self.width, h / self.height
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return Camera(w, h, K, self.dist, self.model)

    def fit_image(self, image: np.ndarray, max_side: int) -> tuple[np.ndarray, "Camera"]:
        """The image resized (area interpolation) so that its longer side is at most max_side, and the camera
        scaled with it; both as they are when the image already fits."""
        scale = min(1.0, max_side / max(self.size))
        if scale == 1.0:
            return image, self
        cam = self.scaled(scale)
        return cv2.resize(image, cam.size, interpolation=cv2.INTER_AREA), cam

    def undistort_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """cv2.remap maps (H, W) float32 that undistort this camera's image onto `without_distortion()`."""
        if self.model == "fisheye":
            return cv2.fisheye.initUndistortRectifyMap(
                self.K, self.fisheye4(), np.eye(3), self.K, self.size, cv2.CV_32FC1
            )
        return cv2.initUndistortRectifyMap(self.K, self.dist if self.dist.size else None, None, self.K, self.size, cv2.CV_32FC1)

    def undistort_image(self, image: np.ndarray, interpolation: int = cv2.INTER_LINEAR) -> tuple[np.ndarray, "Camera"]:
        """The image as `without_distortion()` would see it, and that camera."""
        self.check_image(image.shape)
        if not self.is_distorted:
            return image.copy(), self.without_distortion()
        map_x, map_y = self.undistort_maps()
        return cv2.remap(image, map_x, map_y, interpolation, borderMode=cv2.BORDER_CONSTANT), self.without_distortion()

    def tilt_matrix(self) -> np.ndarray:
        """OpenCV's tilted-sensor matrix (3, 3) from tau_x, tau_y (identity when absent)."""
        d = self.dist14()
        return tilt_projection_matrix(d[12], d[13])

    def to_dict(self) -> dict:
        """camera.json content."""
        out = {"width": self.width, "height": self.height, "K": self.K.tolist(), "model": self.model}
        if self.dist.size:
            out["dist"] = self.dist.tolist()
        return out


def tilt_projection_matrix(tau_x: float, tau_y: float) -> np.ndarray:
    """OpenCV's computeTiltProjectionMatrix (modules/calib3d/src/distortion_model.hpp)."""
    cx, sx, cy, sy = np.cos(tau_x), np.sin(tau_x), np.cos(tau_y), np.sin(tau_y)
    rot_x = np.array([[1, 0, 0], [0, cx, sx], [0, -sx, cx]])
    rot_y = np.array([[cy, 0, -sy], [0, 1, 0], [sy, 0, cy]])
    rot_xy = rot_y @ rot_x
    proj_z = np.array([[rot_xy[2, 2], 0, -rot_xy[0, 2]], [0, rot_xy[2, 2], -rot_xy[1, 2]], [0, 0, 1]])
    return proj_z @ rot_xy
