"""Feature-metric refinement: the cloud points of the rendered view aligned with the photo in XFeat's descriptor space.

Where view and photo share no intensities (a cloud without colour or intensity, shaded from
geometry), the photometric alignment has nothing to align, and matched keypoints carry an
error of their own: cross-modal keypoints sit a pixel or two apart, in a pattern that belongs
to the scene, so even hundreds of pooled PnP inliers leave a few tenths of a degree
(benchmarks/RESULTS.md, stops 17 and 18). The descriptors of XFeat's dense map are what makes
the two images match at all, and they are defined on every cell, not only at keypoints. So:
render the view at the pose, take its descriptor map, lift the cloud points behind cells where
the descriptors change (the view's xyz map) and keep each one's descriptor as its reference;
for a pose, project the points onto the photo's descriptor map and minimise, over SE(3), the
difference of the photo's descriptors there from the references: the Warp kernel
roadreg.kernels.feature_residual gives residuals and Jacobians, Newton's method on the robust cost
(or SciPy least_squares) solves each linearisation, a few rounds a lift. The view is rendered and
lifted again a few times (options.features_lifts), since samples lifted at one pose hold the solve
back towards it.
"""
from __future__ import annotations

import logging
import time

import cv2
import numpy as np
from scipy.optimize import least_squares

from roadreg.camera import Camera
from roadreg.match.base import DenseFeatures
from roadreg.match.xfeat import XFeatMatcher
from roadreg.pose import Pose, se3_exp
from roadreg.refine.geometry import moved, sigmas, working_view
from roadreg.refine.options import RefineOptions
from roadreg.refine.report import Refinement
from roadreg.refine.residuals import FeatureResiduals
from roadreg.refine.robust import minimise
from roadreg.render import Renderer
from roadreg.render.fill import fill_holes

log = logging.getLogger(__name__)
BORDER_PX = 4  # samples keep this far from the view's holes and border, whose descriptors see the emptiness


def _lift(renderer: Renderer, cam: Camera, network: XFeatMatcher, photo_map: DenseFeatures, T: np.ndarray,
          opts: RefineOptions) -> FeatureResiduals | None:
    """Samples of the view rendered at T: the cloud points behind a grid of its pixels where its descriptors
    change most, each with the view's descriptor there; None when too few pixels show the cloud."""
    view = renderer.render(cam, Pose(T), opts.render)
    view_map = network.dense(fill_holes(view.gray, view.valid))
    step = opts.features_stride_px
    rows, cols = (a.ravel() for a in np.mgrid[step // 2:cam.height:step, step // 2:cam.width:step])
    size = 2 * BORDER_PX + 1
    inner = cv2.erode(view.valid.astype(np.uint8), np.ones((size, size), np.uint8)) > 0
    keep = inner[rows, cols]
    rows, cols = rows[keep], cols[keep]
    if rows.size < opts.min_samples:
        return None
    uv = np.stack([cols, rows], 1).astype(np.float64)
    change = np.hypot(view_map.at(uv, view_map.grad_x), view_map.at(uv, view_map.grad_y)).sum(axis=1)
    chosen = np.nonzero(change >= np.quantile(change, opts.features_change_quantile))[0]
    if chosen.size > opts.features_samples:
        chosen = np.sort(np.random.default_rng(opts.seed).choice(chosen, opts.features_samples, replace=False))
    reference = view_map.at(uv[chosen])
    reference /= np.maximum(np.linalg.norm(reference, axis=1, keepdims=True), 1e-6)
    xyz_world = view.xyz_world[rows[chosen], cols[chosen]]
    return FeatureResiduals(xyz_world, reference, photo_map, cam, renderer.cloud.origin, renderer.device)


def _solve_rounds(res: FeatureResiduals, T: np.ndarray, opts: RefineOptions) -> np.ndarray:
    """Up to options.features_rounds solves from T, each on the residuals linearised at its start: the new T.

    The descriptors are bilinear between cells and their derivatives central differences over two cells, a
    smoother slope than the bilinear interpolant's own. Solved on the exact residuals, least_squares' trust
    region judged each step by the interpolant's kinked cost and refused to move (0 of 20 steps taken on
    hku-mlcc poses 0.4-0.8 deg off); on the linearised model, as Gauss-Newton would, it moves them. That model
    is solved by Newton's method on its robust cost (options.features_solver).
    """
    for _ in range(opts.features_rounds):
        T_new = se3_exp(_solve_linearised(res, T, opts)) @ T
        d_rot, d_pos = moved(T_new, T)
        T = T_new
        if d_rot < opts.converged_deg and d_pos < opts.converged_m:
            break
    return T


def _solve_linearised(res: FeatureResiduals, T: np.ndarray, opts: RefineOptions) -> np.ndarray:
    """The se(3) step (6,) minimising the robust cost of the residuals linearised at T (options.features_solver)."""
    if opts.features_solver == "newton":
        return minimise(res.linearised(T, opts.loss, opts.features_f_scale), opts.features_max_steps,
                        opts.features_tol)
    r0, J0 = res.evaluate(np.zeros(6), T)
    return least_squares(lambda d: r0 + J0 @ d, np.zeros(6), jac=lambda d: J0, loss=opts.loss,
                         f_scale=opts.features_f_scale, method="trf", x_scale=1.0, max_nfev=opts.features_max_steps,
                         ftol=opts.features_tol, xtol=opts.features_tol).x


def pixel_misalignment(res: FeatureResiduals, photo_map: DenseFeatures, T: np.ndarray) -> np.ndarray:
    """Per sample (N,), the length (px) of the Gauss-Newton step that would bring its descriptor onto its
    reference on its own, at T: the misalignment its descriptors say it has; inf where off the map."""
    uv, _ = res.project(T)
    r, _ = res.evaluate(np.zeros(6), T)
    r = r.reshape(res.n, -1)
    sx, sy = photo_map.cells_per_px
    G = np.stack([photo_map.at(uv, photo_map.grad_x) * sx, photo_map.at(uv, photo_map.grad_y) * sy], 2)
    GtG = np.einsum("nci,ncj->nij", G, G) + 1e-9 * np.eye(2)
    step = np.linalg.solve(GtG, np.einsum("nci,nc->ni", G, r)[..., None])[..., 0]
    return np.where(res.inside, np.linalg.norm(step, axis=1), np.inf)


def refine_features(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
                    options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) by aligning the rendered view's dense XFeat descriptors with the
    photo's, the photo (H, W) float gray in [0, 1] seen by `camera`; the work is done on the undistorted photo."""
    opts = options or RefineOptions()
    t0 = time.perf_counter()
    cam, photo = working_view(camera, photo_gray, opts.work_side)
    network = XFeatMatcher()
    photo_map = network.dense(photo)
    T = initial.T_cam_from_world.copy()
    res = None
    for lift in range(opts.features_lifts):
        res = _lift(renderer, cam, network, photo_map, T, opts)
        if res is None:
            return Refinement(False, f"features: fewer than {opts.min_samples} pixels of the view show the cloud",
                              None, timings_s={"refine": time.perf_counter() - t0})
        T_lift = T
        T = _solve_rounds(res, T, opts)
        d_rot, d_pos = moved(T, T_lift)
        log.debug("features lift %d: %d samples, moved %.4f deg %.4f m", lift, res.n, d_rot, d_pos)
        if d_rot < opts.converged_deg and d_pos < opts.converged_m:
            break
    misalignment = pixel_misalignment(res, photo_map, T)
    inl = misalignment < opts.features_inlier_px
    timings = {"refine": time.perf_counter() - t0}
    if inl.sum() < max(opts.min_samples, opts.features_min_inliers * res.n):
        return Refinement(False, f"features: only {int(inl.sum())} of {res.n} samples within "
                          f"{opts.features_inlier_px} px of where their descriptors place them (need "
                          f"{opts.features_min_inliers:.0%} and {opts.min_samples})", None, samples=int(inl.sum()),
                          timings_s=timings)
    r, J = res.evaluate(np.zeros(6), T)
    rows = np.repeat(inl, res.channels)
    uv = np.repeat(res.project(T)[0], res.channels, axis=0)
    sigma_r, sigma_t = sigmas(J[rows], r[rows], uv[rows], max(cam.size))
    rms = float(np.sqrt(np.mean(misalignment[inl] ** 2)))
    log.info("features refine: %d samples, %.0f%% inliers, RMS %.2f px, 1-sigma %.3f deg %.3f m, %.1f s",
             res.n, 100 * inl.mean(), rms, sigma_r, sigma_t, timings["refine"])
    return Refinement(True, None, Pose(T), rms, float(inl.mean()), int(inl.sum()), sigma_r, sigma_t,
                      cam.width / camera.width, timings)
