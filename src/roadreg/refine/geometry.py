"""Shared by the refinements: the undistorted working view, one robust solve on SE(3), pose change, and
uncertainty from J^T J."""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from roadreg.camera import Camera
from roadreg.pose import rotation_angle_deg, se3_exp
from roadreg.refine.residuals import EdgeResiduals


def working_view(camera: Camera, photo_gray: np.ndarray, work_side: int) -> tuple[Camera, np.ndarray]:
    """The undistorted pinhole camera (scaled to work_side) and the photo seen by it."""
    photo = np.asarray(photo_gray, np.float32)
    if camera.is_distorted:
        photo, camera = camera.undistort_image(photo)
    photo, camera = camera.fit_image(photo, work_side)
    return camera, photo


def solve_step(res: EdgeResiduals, T: np.ndarray, loss: str, f_scale: float, max_nfev: int,
               tol: float = 1e-8) -> tuple[np.ndarray, float, float]:
    """T <- exp(d) T minimising res's point-to-line residuals (lines fixed), SciPy least_squares with the Warp
    Jacobian (ftol = xtol = tol); returns the new T_cam_from_world and how far it moved (deg, m)."""
    sol = least_squares(lambda d: res.evaluate(d, T)[0], np.zeros(6), jac=lambda d: res.evaluate(d, T)[1],
                        loss=loss, f_scale=f_scale, method="trf", x_scale="jac", max_nfev=max_nfev,
                        ftol=tol, xtol=tol)
    T_new = se3_exp(sol.x) @ T
    return (T_new,) + moved(T_new, T)


def moved(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    ca = -a[:3, :3].T @ a[:3, 3]
    cb = -b[:3, :3].T @ b[:3, 3]
    return rotation_angle_deg(a[:3, :3], b[:3, :3]), float(np.linalg.norm(ca - cb))


def sigmas(sigma2: float, J: np.ndarray) -> tuple[float, float]:
    """1-sigma rotation (deg) and camera-centre (m) uncertainty, largest axis, from sigma^2 (J^T J)^-1.

    Under T <- exp(rho, phi) T the centre moves by -R^T rho, so its covariance has the rho block's eigenvalues.
    """
    try:
        cov = sigma2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return float("inf"), float("inf")
    if not np.all(np.isfinite(cov)):
        return float("inf"), float("inf")
    sigma_t = float(np.sqrt(max(np.max(np.linalg.eigvalsh(cov[:3, :3])), 0.0)))
    sigma_r = float(np.degrees(np.sqrt(max(np.max(np.linalg.eigvalsh(cov[3:, 3:])), 0.0))))
    return sigma_r, sigma_t
