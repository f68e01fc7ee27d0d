"""Shared by the refinements: the undistorted working view, one robust solve on SE(3), pose change, and
uncertainty from J^T J and the residuals."""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from roadreg.camera import Camera
from roadreg.pose import rotation_angle_deg, se3_exp
from roadreg.refine.residuals import EdgeResiduals

# the uncertainty's tiles across the image's longer side; with tiles of 64, 128 or 256 px at 1280 px the errors of
# converged runs were about the same multiple of it (benchmarks/RESULTS.md, stop 18)
TILES_PER_SIDE = 10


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


def sigmas(J: np.ndarray, r: np.ndarray, uv_px: np.ndarray, image_side_px: int) -> tuple[float, float]:
    """1-sigma rotation (deg) and camera-centre (m) uncertainty, largest axis, of a fit with residuals r (M,),
    Jacobian J (M, 6) and the pixel uv_px (M, 2) each residual belongs to, in an image whose longer side is
    image_side_px.

    The larger of two covariances: sigma^2 (J^T J)^-1, which takes the residuals as independent, and the
    cluster-robust (J^T J)^-1 (sum_c J_c^T r_c r_c^T J_c) (J^T J)^-1 over square tiles a tenth of that side (128 px
    at 1280), which lets the residuals of one tile share an error (a stretch of edge, a textured patch). Neither
    sees a bias that every tile shares or a wrong basin: on converged synthetic runs the errors were still 1-13
    times the result (benchmarks/RESULTS.md, stop 18). Under T <- exp(rho, phi) T the centre moves by -R^T rho,
    so its covariance has the rho block's eigenvalues.
    """
    try:
        A_inv = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return float("inf"), float("inf")
    tile_px = max(image_side_px / TILES_PER_SIDE, 1.0)
    _, tile = np.unique(np.floor(uv_px / tile_px).astype(np.int64), axis=0, return_inverse=True)
    tiles = int(tile.max()) + 1
    per_tile = np.zeros((tiles, 6))
    np.add.at(per_tile, tile.ravel(), J * r[:, None])
    covs = (A_inv * float(np.sum(r**2) / max(J.shape[0] - 6, 1)),  # independent residuals
            A_inv @ (per_tile.T @ per_tile) @ A_inv * tiles / max(tiles - 1, 1))  # shared within a tile
    if not all(np.all(np.isfinite(c)) for c in covs):
        return float("inf"), float("inf")

    def largest_sd(block: slice) -> float:
        return max(float(np.sqrt(max(np.max(np.linalg.eigvalsh(c[block, block])), 0.0))) for c in covs)

    return float(np.degrees(largest_sd(slice(3, 6)))), largest_sd(slice(0, 3))
