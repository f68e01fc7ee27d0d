"""Residuals of fixed 3D samples evaluated by Warp: point-to-line on the photo's edges (EdgeResiduals) and
feature-metric on the photo's dense descriptor map (FeatureResiduals)."""
from __future__ import annotations

import numpy as np

from roadreg.camera import Camera
from roadreg.device import init_warp, resolve_device
from roadreg.match.base import DenseFeatures
from roadreg.pose import se3_exp
from roadreg.refine.robust import DeviceLinearModel, HostLinearModel


class _Samples:
    """3D samples (N, 3) world stored relative to `origin_world` (float32 on the device), pinhole camera; the
    latest evaluation is kept, since least_squares asks for residuals and Jacobian in two calls at one point."""

    def __init__(self, xyz_world: np.ndarray, camera: Camera, origin_world: np.ndarray, device: str | None):
        self.wp = init_warp()
        self.device = resolve_device(device)
        self.origin = np.asarray(origin_world, np.float64)
        self.camera = camera
        self.local = (np.asarray(xyz_world, np.float64) - self.origin).astype(np.float32)
        self._points = self.wp.array(self.local, dtype=self.wp.vec3, device=self.device)
        self.n = self.local.shape[0]
        self._last = None  # (key, result) of the latest evaluation

    def local_pose(self, T_cam_from_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) with X_cam = R X_local + t."""
        R = T_cam_from_world[:3, :3]
        return R, T_cam_from_world[:3, 3] + R @ self.origin

    def project(self, T_cam_from_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) of the samples (pinhole) and whether each is in front (N,)."""
        R, t = self.local_pose(T_cam_from_world)
        xc = self.local.astype(np.float64) @ R.T + t
        front = xc[:, 2] > 1e-3
        z = np.where(front, xc[:, 2], 1.0)
        K = self.camera.K
        uv = np.stack([K[0, 0] * xc[:, 0] / z + K[0, 2], K[1, 1] * xc[:, 1] / z + K[1, 2]], 1)
        return uv, front

    def _cached(self, key: tuple, compute) -> tuple[np.ndarray, np.ndarray]:
        if self._last is None or self._last[0] != key:
            self._last = (key, compute())
        return self._last[1][0].copy(), self._last[1][1].copy()  # copies: scipy scales its arrays in place

    def _pose_args(self, delta: np.ndarray, T0: np.ndarray) -> list:
        R, t = self.local_pose(se3_exp(np.asarray(delta, np.float64)) @ T0)
        K = self.camera.K
        return [self._points, self.wp.mat33(*R.astype(np.float32).ravel()), self.wp.vec3(*t.astype(np.float32)),
                float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])]


class EdgeResiduals(_Samples):
    """Samples (N, 3) world -> point-to-line residuals and Jacobians for a pose T = exp(delta) T0, pinhole
    camera; the lines (q0, n) are fixed by `set_lines` between solves."""

    def __init__(self, xyz_world: np.ndarray, camera: Camera, origin_world: np.ndarray, device: str | None = "cpu"):
        super().__init__(xyz_world, camera, origin_world, device)
        self._res = self.wp.zeros(self.n, dtype=float, device=self.device)
        self._jac = self.wp.zeros((self.n, 6), dtype=float, device=self.device)
        self._lines_version = 0
        self.set_lines(np.zeros((self.n, 2)), np.tile([1.0, 0.0], (self.n, 1)), np.ones(self.n, bool))

    def set_lines(self, q0: np.ndarray, normal: np.ndarray, active: np.ndarray) -> None:
        """Fix the associated line (point q0, unit normal) of every sample; inactive samples weigh 0."""
        self.active = np.asarray(active, bool)
        self._lines_version += 1
        wp = self.wp
        self._q0 = wp.array(np.asarray(q0, np.float32), dtype=wp.vec2, device=self.device)
        self._normal = wp.array(np.where(self.active[:, None], normal, 0.0).astype(np.float32), dtype=wp.vec2,
                                device=self.device)

    def evaluate(self, delta: np.ndarray, T0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (M,) and Jacobian (M, 6) of the active samples at T = exp(delta) T0.

        One kernel launch gives both.
        """
        from roadreg.kernels.edge_residual import point_to_line

        def compute():
            self.wp.launch(kernel=point_to_line, dim=self.n,
                           inputs=self._pose_args(delta, T0) + [self._q0, self._normal],
                           outputs=[self._res, self._jac], device=self.device)
            return (self._res.numpy()[self.active].astype(np.float64),
                    self._jac.numpy()[self.active].astype(np.float64))

        key = (np.asarray(delta, np.float64).tobytes(), np.asarray(T0, np.float64).tobytes(), self._lines_version)
        return self._cached(key, compute)


class FeatureResiduals(_Samples):
    """Samples (N, 3) world, each with a reference descriptor (N, C) -> feature-metric residuals against the
    photo's dense map (N * C,) and Jacobians (N * C, 6) for a pose T = exp(delta) T0, pinhole camera. Samples
    that leave the map give zero rows, so the count stays fixed while the pose moves."""

    def __init__(self, xyz_world: np.ndarray, reference: np.ndarray, photo: DenseFeatures, camera: Camera,
                 origin_world: np.ndarray, device: str | None = "cpu"):
        super().__init__(xyz_world, camera, origin_world, device)
        wp = self.wp
        self.channels = photo.feats.shape[2]
        self.cells_per_px = photo.cells_per_px
        self._maps = [wp.array(m, dtype=float, device=self.device) for m in (photo.feats, photo.grad_x, photo.grad_y)]
        self._ref = wp.array(np.asarray(reference, np.float32), dtype=float, device=self.device)
        self._res = wp.zeros((self.n, self.channels), dtype=float, device=self.device)
        self._jac = wp.zeros((self.n, self.channels, 6), dtype=float, device=self.device)
        self._inside = wp.zeros(self.n, dtype=int, device=self.device)
        self.inside = np.zeros(self.n, bool)  # of the latest evaluation

    def _launch(self, delta: np.ndarray, T0: np.ndarray) -> None:
        from roadreg.kernels.feature_residual import feature_residual

        self.wp.launch(kernel=feature_residual, dim=self.n,
                       inputs=self._pose_args(delta, T0) + [float(s) for s in self.cells_per_px] + self._maps
                       + [self._ref], outputs=[self._res, self._jac, self._inside], device=self.device)

    def evaluate(self, delta: np.ndarray, T0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (N * C,) and Jacobian (N * C, 6), sample-major, at T = exp(delta) T0 (one kernel launch)."""

        def compute():
            self._launch(delta, T0)
            self.inside = self._inside.numpy().astype(bool)
            return (self._res.numpy().reshape(-1).astype(np.float64),
                    self._jac.numpy().reshape(-1, 6).astype(np.float64))

        return self._cached((np.asarray(delta, np.float64).tobytes(), np.asarray(T0, np.float64).tobytes()), compute)

    def linearised(self, T0: np.ndarray, loss: str, f_scale: float) -> HostLinearModel | DeviceLinearModel:
        """The robust cost of the residuals linearised at T0, in delta. On CUDA the residuals and Jacobian stay
        on the device, whose kernel sums the cost's terms (DeviceLinearModel); on the CPU they come to NumPy
        (HostLinearModel), whose matrix products form the 6 x 6 Hessian faster than Warp's one CPU thread a
        launch (hku-mlcc's alignment: 8.4-10.0 s a run against 12.5-14.9 s; benchmarks/RESULTS.md, stop 27)."""
        if not self.device.startswith("cuda"):
            return HostLinearModel(*self.evaluate(np.zeros(6), T0), loss, f_scale)
        self._launch(np.zeros(6), T0)  # the model reads the kernel's arrays, which the next launch overwrites
        return DeviceLinearModel(self._res, self._jac, loss, f_scale)
