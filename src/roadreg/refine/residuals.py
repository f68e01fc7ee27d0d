"""Point-to-line residuals of fixed 3D edge samples on the photo's edge field, evaluated by Warp."""
from __future__ import annotations

import numpy as np

from roadreg.camera import Camera
from roadreg.device import init_warp, resolve_device
from roadreg.pose import se3_exp


class EdgeResiduals:
    """Samples (N, 3) world -> residuals and Jacobians for a pose T = exp(delta) T0, pinhole camera.

    The samples are stored relative to `origin_world` (float32 on the device); the lines
    (q0, n) are fixed by `associate` between solves.
    """

    def __init__(self, xyz_world: np.ndarray, camera: Camera, origin_world: np.ndarray, device: str | None = "cpu"):
        self.wp = init_warp()
        self.device = resolve_device(device)
        self.origin = np.asarray(origin_world, np.float64)
        self.camera = camera
        self.local = (np.asarray(xyz_world, np.float64) - self.origin).astype(np.float32)
        self._points = self.wp.array(self.local, dtype=self.wp.vec3, device=self.device)
        self.n = self.local.shape[0]
        self._res = self.wp.zeros(self.n, dtype=float, device=self.device)
        self._jac = self.wp.zeros((self.n, 6), dtype=float, device=self.device)
        self._last = None  # (key, result) of the latest evaluation
        self._lines_version = 0
        self.set_lines(np.zeros((self.n, 2)), np.tile([1.0, 0.0], (self.n, 1)), np.ones(self.n, bool))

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

        One kernel launch gives both; least_squares asks for them in two calls at the same
        point, so the last result is kept for the second.
        """
        from roadreg.kernels.edge_residual import point_to_line

        key = (np.asarray(delta, np.float64).tobytes(), np.asarray(T0, np.float64).tobytes(), self._lines_version)
        if self._last is not None and self._last[0] == key:
            return self._last[1][0].copy(), self._last[1][1].copy()  # copies: scipy scales its arrays in place
        wp = self.wp
        R, t = self.local_pose(se3_exp(np.asarray(delta, np.float64)) @ T0)
        K = self.camera.K
        wp.launch(kernel=point_to_line, dim=self.n,
                  inputs=[self._points, wp.mat33(*R.astype(np.float32).ravel()), wp.vec3(*t.astype(np.float32)),
                          float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), self._q0, self._normal],
                  outputs=[self._res, self._jac], device=self.device)
        out = self._res.numpy()[self.active].astype(np.float64), self._jac.numpy()[self.active].astype(np.float64)
        self._last = (key, out)
        return out[0].copy(), out[1].copy()
