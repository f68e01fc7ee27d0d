"""Photometric refinement: the cloud points behind the rendered view's textured pixels aligned with the photo.

Direct image alignment on SE(3), coarse to fine. Both images are blurred and locally
normalised (mean and contrast removed over a window), which takes out exposure and most
of the survey-vs-photo shading difference. At each level the view is rendered at the
current pose; the cloud points its strongest-gradient pixels show become fixed 3D samples,
each carrying the normalised view's value v_i where it projects (options.photometric_at
"pixels": those pixels' own 3D points and values); for a pose, sample i projects to p_i and
its residual is I(p_i) - v_i with I the normalised photo. Linearised at the current projection p0,
I(p) - v = g . (p - p0) + I(p0) - v with g the photo gradient there: a point-to-line
residual with normal g through q0 = p0 - g (I(p0) - v) / |g|^2, so the edge
refinement's Warp kernel (EdgeResiduals) gives residuals and Jacobians; the lines are
re-linearised between solves. A Cauchy loss keeps shadows and moved cars, which differ
between survey and photo, from pulling. Samples lifted at one pose hold the solve back towards
it, so the finest level renders and lifts them again partway (options.photometric_final_lifts).
"""
from __future__ import annotations

import logging
import time
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.pose import Pose
from roadreg.refine.geometry import sigmas, solve_step, working_view
from roadreg.refine.options import RefineOptions
from roadreg.refine.report import Refinement
from roadreg.refine.residuals import EdgeResiduals
from roadreg.render import RenderOptions, Renderer, RenderResult
from roadreg.render.fill import fill_holes
from roadreg.sampling import sample_at
from roadreg.similarity import local_ncc, normalised_clipped

log = logging.getLogger(__name__)


def _gradient(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3) / 8.0, cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3) / 8.0


def _sample(img: np.ndarray, uv: np.ndarray, outside: float) -> np.ndarray:
    return sample_at(img, uv[:, 0], uv[:, 1], border_value=outside)


class _Level:
    """The photo at one scale: its camera, normalised image and gradient."""

    def __init__(self, cam_full: Camera, photo_full: np.ndarray, scale: float, blur_px: float, opts: RefineOptions):
        self.scale = scale
        self.camera = cam_full.scaled(scale) if scale < 1.0 else cam_full
        photo = cv2.resize(photo_full, self.camera.size, interpolation=cv2.INTER_AREA) if scale < 1.0 else photo_full
        self.blur_px = blur_px
        self.window_px = opts.normalise_px * scale + 2.0
        self.image = normalised_clipped(photo, blur_px, self.window_px)
        self.gx, self.gy = _gradient(self.image)


def _lift(renderer: Renderer, level: _Level, T: np.ndarray, opts: RefineOptions):
    """Samples of the view rendered at T: (EdgeResiduals over their world points, their normalised values)."""
    view = renderer.render(level.camera, Pose(T), opts.render)
    img = normalised_clipped(fill_holes(view.gray, view.valid), level.blur_px, level.window_px)
    gx, gy = _gradient(img)
    mag = np.hypot(gx, gy)
    inner = cv2.erode(view.valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0  # no hole or border edges
    if inner.sum() < opts.min_samples:
        return None, None
    rows, cols = np.nonzero(inner & (mag > np.quantile(mag[inner], opts.gradient_quantile)))
    if opts.photometric_at == "points":
        xyz_world, values = _shown_points(renderer.cloud, view, img, rows, cols, T, opts.render)
    else:
        xyz_world, values = view.xyz_world[rows, cols], img[rows, cols].astype(np.float64)
    if values.size > opts.photometric_samples:
        keep = np.sort(np.random.default_rng(opts.seed).choice(values.size, opts.photometric_samples, replace=False))
        xyz_world, values = xyz_world[keep], values[keep]
    return EdgeResiduals(xyz_world, level.camera, renderer.cloud.origin, renderer.device), values


def _shown_points(cloud: PointCloud, view: RenderResult, img: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                  T: np.ndarray, render: RenderOptions) -> tuple[np.ndarray, np.ndarray]:
    """The cloud points the pixels (rows, cols) show, once each: xyz_world (N, 3) and the normalised view img
    where each projects under T (bilinear). Where the survey is sparser than the pixels, a pixel's texture is
    its nearest point's value spread over a cell; the point itself carries that value at its true place, so
    the samples hold no resampling offset. Points farther than the render's foreground threshold from what their
    own pixel shows (hidden behind it) are left out."""
    index = np.unique(view.source_index[rows, cols])
    index = index[index >= 0]
    xyz_world = cloud.xyz_local[index].astype(np.float64) + cloud.origin
    xyz_cam = xyz_world @ T[:3, :3].T + T[:3, 3]
    uv, front = view.camera.project(xyz_cam)
    values = _sample(img, uv, np.nan)
    shown_depth = sample_at(view.depth, uv[:, 0], uv[:, 1], cv2.INTER_NEAREST, border_value=np.nan)
    with np.errstate(invalid="ignore"):  # NaN: an empty pixel or outside the view, which shows no point
        ok = front & np.isfinite(values) & (np.abs(shown_depth - xyz_cam[:, 2])
                                            <= render.xi + render.xi_rel * xyz_cam[:, 2])
    return xyz_world[ok], values[ok].astype(np.float64)


def _linearise(res: EdgeResiduals, values: np.ndarray, level: _Level, T: np.ndarray) -> np.ndarray:
    """Fix each sample's line at its projection under T; returns the gradient norms (0 where inactive)."""
    uv, front = res.project(T)
    err = _sample(level.image, uv, np.nan) - values
    g = np.stack([_sample(level.gx, uv, 0.0), _sample(level.gy, uv, 0.0)], 1).astype(np.float64)
    g2 = np.sum(g * g, axis=1)
    active = front & np.isfinite(err) & (g2 > 1e-4)
    step = np.where(active, np.nan_to_num(err) / np.maximum(g2, 1e-4), 0.0)
    res.set_lines(uv - g * step[:, None], g, active)
    return np.where(active, np.sqrt(g2), 0.0)


def _solve_rounds(res: EdgeResiduals, values: np.ndarray, level: _Level, T: np.ndarray, rounds: int,
                  opts: RefineOptions) -> np.ndarray | str:
    """Up to `rounds` re-linearised solves of fixed samples from T: the new T, or the reason it failed (str)."""
    for _ in range(rounds):
        if np.count_nonzero(_linearise(res, values, level, T)) < opts.min_samples:
            return (f"fewer than {opts.min_samples} rendered pixels land on the photo with texture at "
                    f"scale {level.scale}: the pose is too far off")
        T, d_rot, d_pos = solve_step(res, T, "cauchy", opts.photometric_f_scale, 20, opts.photometric_tol)
        log.debug("photometric scale %.3f blur %.1f: %d samples, moved %.4f deg %.4f m", level.scale, level.blur_px,
                  int(res.active.sum()), d_rot, d_pos)
        if d_rot < opts.converged_deg and d_pos < opts.converged_m:
            break
    return T


def _align(renderer: Renderer, cam_full: Camera, photo_full: np.ndarray, T: np.ndarray,
           levels: tuple[tuple[float, float], ...], opts: RefineOptions):
    """Coarse to fine over `levels` from T: (T, samples, values, finest level), or the reason it failed (str).

    Levels before the finest take photometric_coarse_rounds solves; the finest is lifted
    photometric_final_lifts times, its photometric_rounds solves split between the lifts."""
    res = values = level = None
    for i, (scale, blur_px) in enumerate(levels):
        level = _Level(cam_full, photo_full, scale, blur_px, opts)
        finest = i == len(levels) - 1
        lifts = opts.photometric_final_lifts if finest else 1
        rounds = -(-opts.photometric_rounds // lifts) if finest else opts.photometric_coarse_rounds
        for _ in range(lifts):
            res, values = _lift(renderer, level, T, opts)
            if res is None or res.n < opts.min_samples:
                return f"the view rendered at scale {scale} has fewer than {opts.min_samples} textured pixels"
            solved = _solve_rounds(res, values, level, T, rounds, opts)
            if isinstance(solved, str):
                return solved
            T = solved
    return T, res, values, level


def _similarity(renderer: Renderer, cam_full: Camera, photo_full: np.ndarray, T: np.ndarray,
                opts: RefineOptions) -> float:
    view = renderer.render(cam_full, Pose(T), opts.render)
    return local_ncc(view.gray, photo_full, view.valid)


def refine_photometric(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
                       options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) by aligning the rendered view's texture with the photo (H, W) float
    gray in [0, 1], the camera's own image; the work is done on the undistorted photo (a pinhole camera).

    With options.photometric_wide_start, a second run starts with those heavily blurred levels (a wider
    basin, but one that shadows and foliage can bias); the run whose view resembles the photo more (local
    NCC at the working size) is kept; the two may run in two threads (options.parallel_runs)."""
    opts = options or RefineOptions()
    t0 = time.perf_counter()
    cam_full, photo_full = working_view(camera, photo_gray, opts.work_side)
    T0 = initial.T_cam_from_world.copy()
    schedules = [opts.photometric_levels]
    if opts.photometric_wide_start:
        schedules.append(opts.photometric_wide_start + opts.photometric_levels)

    def aligned_and_scored(levels):
        out = _align(renderer, cam_full, photo_full, T0, levels, opts)
        return out if isinstance(out, str) else (_similarity(renderer, cam_full, photo_full, out[0], opts),) + out

    parallel = renderer.device == "cpu" if opts.parallel_runs is None else opts.parallel_runs
    if parallel and len(schedules) > 1:
        # the wide run in one worker, the first here: this thread's render images are reused across calls
        with ThreadPoolExecutor(max_workers=1) as pool:
            wide = pool.submit(aligned_and_scored, schedules[1])
            outs = [aligned_and_scored(schedules[0]), wide.result()]
    else:
        outs = [aligned_and_scored(levels) for levels in schedules]
    runs = [out for out in outs if not isinstance(out, str)]
    reasons = [out for out in outs if isinstance(out, str)]
    if not runs:
        return Refinement(False, reasons[0], None, timings_s={"refine": time.perf_counter() - t0})
    similarity, T, res, values, level = max(runs, key=lambda run: run[0])
    log.debug("photometric runs: local NCC %s", ", ".join(f"{run[0]:.3f}" for run in runs))
    g = _linearise(res, values, level, T)
    r, J = res.evaluate(np.zeros(6), T)
    r_px = r / g[res.active]  # intensity residual over the gradient: the misalignment along it (px)
    inl = np.abs(r_px) < opts.inlier_px
    if inl.sum() < max(opts.min_samples, 7):
        return Refinement(False, f"only {int(inl.sum())} rendered pixels fit the photo within {opts.inlier_px} px",
                          None, samples=int(res.active.sum()), timings_s={"refine": time.perf_counter() - t0})
    uv = res.project(T)[0][res.active]
    sigma_r, sigma_t = sigmas(J[inl], r[inl], uv[inl], max(level.camera.size))
    timings = {"refine": time.perf_counter() - t0}
    rms = float(np.sqrt(np.mean(r_px[inl] ** 2)))
    log.info("photometric refine: %d samples, %.0f%% inliers, RMS %.2f px, 1-sigma %.3f deg %.3f m, NCC %.3f, %.1f s",
             int(res.active.sum()), 100 * inl.mean(), rms, sigma_r, sigma_t, similarity, timings["refine"])
    return Refinement(True, None, Pose(T), rms, float(inl.mean()), int(res.active.sum()), sigma_r, sigma_t,
                      level.camera.width / camera.width, timings, similarity)
