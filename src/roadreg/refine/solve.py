"""Line-feature refinement: photo edges vs 3D edges of the rendered view, point-to-line residuals,
SciPy least_squares with the Warp-computed analytic Jacobian, re-associating coarse to fine."""
from __future__ import annotations

import logging
import time

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.edges import EdgeField, edge_mask, sample_edges, view_edge_mask
from roadreg.pose import Pose
from roadreg.refine.blas import blas_threads
from roadreg.refine.geometry import sigmas, solve_step, working_view
from roadreg.refine.options import RefineOptions
from roadreg.refine.photometric import refine_photometric
from roadreg.refine.report import Refinement
from roadreg.refine.residuals import EdgeResiduals
from roadreg.refine.views import refine_views
from roadreg.render import Renderer

log = logging.getLogger(__name__)


def refine_edges(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
           options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) so that the cloud's 3D edges fall on the photo's edges.

    photo_gray: (H, W) float in [0, 1], the camera's own (possibly distorted) image. The work is
    done on the undistorted image (a pinhole camera), which is exact and keeps the residuals simple.
    """
    opts = options or RefineOptions()
    t0 = time.perf_counter()
    cam_full, photo_full = working_view(camera, photo_gray, opts.work_side)
    T = initial.T_cam_from_world.copy()
    cos_max = np.cos(np.radians(opts.max_normal_angle_deg))
    level_cache: dict[float, tuple[Camera, EdgeField]] = {}

    def level(scale: float) -> tuple[Camera, EdgeField]:
        if scale not in level_cache:
            cam = cam_full.scaled(scale) if scale < 1.0 else cam_full
            photo = cv2.resize(photo_full, cam.size, interpolation=cv2.INTER_AREA) if scale < 1.0 else photo_full
            level_cache[scale] = (cam, EdgeField.from_mask(edge_mask(photo, opts.edges)))
        return level_cache[scale]

    def lift(cam: Camera, T_now: np.ndarray) -> tuple[EdgeResiduals, np.ndarray]:
        view = renderer.render(cam, Pose(T_now), opts.render)
        mask = view_edge_mask(view, opts.edges, opts.geometric_edges)
        xyz, uv = sample_edges(view, mask, opts.max_samples, seed=opts.seed)
        _, normal, _, _ = EdgeField.from_mask(mask).lookup(uv)
        return EdgeResiduals(xyz, cam, Pose(T_now).centre_world, renderer.device), normal

    def associate(res: EdgeResiduals, view_normal: np.ndarray, field_: EdgeField, T_now: np.ndarray, radius: float) -> int:
        uv, front = res.project(T_now)
        q0, n, dist, straight = field_.lookup(uv)
        aligned = np.abs(np.einsum("ij,ij->i", n, view_normal)) > cos_max
        active = front & (dist <= radius) & (straight > opts.min_straightness) & aligned
        res.set_lines(q0, n, active)
        return int(active.sum())

    def failed(reason: str, **kw) -> Refinement:
        return Refinement(False, reason, None, timings_s={"refine": time.perf_counter() - t0}, **kw)

    lifted_scale = None
    for scale, radius in opts.levels:
        cam, field_ = level(scale)
        if scale != lifted_scale:  # a level at the same scale keeps the 3D samples: the pose barely moved
            res, view_normal = lift(cam, T)
            lifted_scale = scale
            if res.n < opts.min_samples:
                return failed(f"the rendered view has only {res.n} edge samples (need {opts.min_samples})")
        for _ in range(opts.rounds):
            if associate(res, view_normal, field_, T, radius) < opts.min_samples:
                return failed(f"fewer than {opts.min_samples} rendered edges lie within {radius:.0f} px of a photo "
                              f"edge at scale {scale}: the pose is too far off or the images share no edges")
            T, d_rot, d_pos = solve_step(res, T, opts.loss, max(opts.f_scale_px, radius / 3.0), 30)
            log.debug("scale %.2f radius %.1f px: %d samples, moved %.4f deg %.4f m", scale, radius,
                      int(res.active.sum()), d_rot, d_pos)
            if d_rot < opts.converged_deg and d_pos < opts.converged_m:
                break
    n_active = associate(res, view_normal, field_, T, opts.levels[-1][1])
    r, J = res.evaluate(np.zeros(6), T)
    inl = np.abs(r) < opts.inlier_px
    if inl.sum() < max(opts.min_samples, 7):
        return failed(f"only {int(inl.sum())} edge samples fit the photo within {opts.inlier_px} px", samples=n_active)
    rms = float(np.sqrt(np.mean(r[inl] ** 2)))
    sigma2 = float(np.sum(r[inl] ** 2) / max(int(inl.sum()) - 6, 1))
    sigma_r, sigma_t = sigmas(sigma2, J[inl])
    frac = float(inl.mean())
    timings = {"refine": time.perf_counter() - t0}
    log.info("refine: %d samples, %.0f%% inliers, RMS %.2f px, 1-sigma %.3f deg %.3f m, %.1f s",
             n_active, 100 * frac, rms, sigma_r, sigma_t, timings["refine"])
    return Refinement(True, None, Pose(T), rms, frac, n_active, sigma_r, sigma_t, cam.width / camera.width, timings)


def refine(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
           options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) against the photo (H, W) float gray in [0, 1] with the method of
    options.method: "photometric" (roadreg.refine.photometric), "edges" (line features, this module) or "views"
    (pooled views, roadreg.refine.views), with the BLAS library on options.blas_threads threads meanwhile."""
    opts = options or RefineOptions()
    with blas_threads(opts.blas_threads):
        if opts.method == "photometric":
            return refine_photometric(renderer, camera, photo_gray, initial, opts)
        if opts.method == "views":
            return refine_views(renderer, camera, photo_gray, initial, opts)
        return refine_edges(renderer, camera, photo_gray, initial, opts)
