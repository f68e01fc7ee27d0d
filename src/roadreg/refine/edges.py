"""Line-feature refinement: photo edges vs 3D edges of the rendered view, point-to-line residuals,
SciPy least_squares with the Warp-computed analytic Jacobian, re-associating coarse to fine."""
from __future__ import annotations

import logging
import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Iterable

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.edges import EdgeField, edge_normals, edges_and_gradient, sample_edges, view_edges
from roadreg.pose import Pose
from roadreg.refine.geometry import sigmas, solve_step, working_view
from roadreg.refine.options import RefineOptions
from roadreg.refine.report import Refinement
from roadreg.refine.residuals import EdgeResiduals
from roadreg.render import Renderer, RenderResult
from roadreg.similarity import local_ncc

log = logging.getLogger(__name__)

Levels = tuple[tuple[float, float], ...]


class _LineFeatures:
    """The photo's edge fields per scale, and the coarse-to-fine loop of lifting, associating and solving."""

    def __init__(self, renderer: Renderer, cam_full: Camera, photo_full: np.ndarray, opts: RefineOptions):
        self.renderer, self.cam_full, self.photo_full, self.opts = renderer, cam_full, photo_full, opts
        self.cos_max = np.cos(np.radians(opts.max_normal_angle_deg))
        self._levels: dict[float, Future] = {}  # (camera, photo, field) by scale, some made in the background
        self._views: dict[tuple[float, bytes], RenderResult] = {}  # coarse views by (scale, pose)

    def level(self, scale: float) -> tuple[Camera, np.ndarray, EdgeField]:
        """The camera, photo and photo edge field at `scale` of the working size."""
        if scale not in self._levels:
            made = Future()
            made.set_result(self._make_level(scale))
            self._levels[scale] = made
        return self._levels[scale].result()

    def prefetch(self, scales: Iterable[float], pool: ThreadPoolExecutor) -> None:
        """Make the levels at `scales` in `pool`, in that order, while the caller renders and solves: a level
        depends on the photo alone, and the solves leave a core idle (issue 6's speed case: benchmarks/RESULTS.md,
        stop 29)."""
        for scale in dict.fromkeys(scales):
            if scale not in self._levels:
                self._levels[scale] = pool.submit(self._make_level, scale)

    def _make_level(self, scale: float) -> tuple[Camera, np.ndarray, EdgeField]:
        opts = self.opts
        cam = self.cam_full.scaled(scale) if scale < 1.0 else self.cam_full
        photo = (cv2.resize(self.photo_full, cam.size, interpolation=cv2.INTER_AREA) if scale < 1.0
                 else self.photo_full)
        mask, gradient = edges_and_gradient(photo, opts.edges, model=opts.edge_model)
        field = EdgeField.from_mask(mask, bins=opts.direction_bins, bin_width_deg=opts.max_normal_angle_deg,
                                    gradient=gradient if opts.edge_polarity else None)
        return cam, photo, field

    def view(self, scale: float, T: np.ndarray) -> RenderResult:
        """The view at `scale` from T_cam_from_world; views below full scale are kept for the coarse starts."""
        key = (scale, T.tobytes())
        if key in self._views:
            return self._views[key]
        view = self.renderer.render(self.level(scale)[0], Pose(T), self.opts.render)
        if scale < 1.0:
            self._views[key] = view
        return view

    def similarity(self, scale: float, T: np.ndarray) -> float:
        """Local NCC of the view from T with the photo at `scale`."""
        view = self.view(scale, T)
        return local_ncc(view.gray, self.level(scale)[1], view.valid)

    def lift(self, scale: float, T: np.ndarray) -> tuple[EdgeResiduals, np.ndarray]:
        """3D edge samples of the view from T, and each one's edge normal (N, 2) in that view."""
        opts = self.opts
        view = self.view(scale, T)
        mask, gradient = view_edges(view, opts.edges, opts.geometric_edges, opts.edge_model)
        xyz, uv = sample_edges(view, mask, opts.max_samples, seed=opts.seed)
        normal = edge_normals(mask, uv, gradient=gradient if opts.edge_polarity else None)
        cam = self.level(scale)[0]
        return EdgeResiduals(xyz, cam, Pose(T).centre_world, self.renderer.device), normal

    def associate(self, res: EdgeResiduals, view_normal: np.ndarray, field: EdgeField, T: np.ndarray,
                  radius: float) -> int:
        """Fix each sample's photo line: the nearest photo edge within `radius` px that runs like it."""
        uv, front = res.project(T)
        q0, n, dist, straight = field.lookup(uv, view_normal)
        cos = np.einsum("ij,ij->i", n, view_normal)
        aligned = (cos if self.opts.edge_polarity else np.abs(cos)) > self.cos_max
        active = front & (dist <= radius) & (straight > self.opts.min_straightness) & aligned
        res.set_lines(q0, n, active)
        return int(active.sum())

    def run(self, levels: Levels, T: np.ndarray) -> tuple[np.ndarray, EdgeResiduals, np.ndarray, EdgeField] | str:
        """The levels from T: the end pose and the last level's samples, normals and field; or why it failed."""
        opts = self.opts
        lifted_scale = None
        for scale, radius in levels:
            field = self.level(scale)[2]
            if scale != lifted_scale:  # a level at the scale of the one before keeps its samples
                res, view_normal = self.lift(scale, T)
                lifted_scale = scale
                if res.n < opts.min_samples:
                    return f"the rendered view has only {res.n} edge samples (need {opts.min_samples})"
            for _ in range(opts.rounds):
                if self.associate(res, view_normal, field, T, radius) < opts.min_samples:
                    return (f"fewer than {opts.min_samples} rendered edges lie within {radius:.0f} px of a photo "
                            f"edge at scale {scale}: the pose is too far off or the images share no edges")
                T, d_rot, d_pos = solve_step(res, T, opts.loss, max(opts.f_scale_px, radius / 3.0), 30)
                log.debug("scale %.3f radius %.1f px: %d samples, moved %.4f deg %.4f m", scale, radius,
                          int(res.active.sum()), d_rot, d_pos)
                if d_rot < opts.converged_deg and d_pos < opts.converged_m:
                    break
        return T, res, view_normal, field

    def coarse_start(self, T: np.ndarray) -> np.ndarray:
        """T itself or the end of one of the coarse starts, whichever view resembles the photo most."""
        opts = self.opts
        candidates = [T]
        for levels in opts.coarse_starts:
            out = self.run(levels, T)
            if isinstance(out, str):
                log.debug("coarse start %s: %s", levels, out)
            else:
                candidates.append(out[0])
        if len(candidates) == 1:
            return T
        scores = [self.similarity(opts.coarse_check_scale, c) for c in candidates]
        log.debug("coarse starts: NCC %s (the first: the initial pose)", ", ".join(f"{s:.3f}" for s in scores))
        self._views.clear()
        return candidates[int(np.argmax(scores))]


def refine_edges(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
                 options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) so that the cloud's 3D edges fall on the photo's edges.

    photo_gray: (H, W) float in [0, 1], the camera's own (possibly distorted) image. The work is
    done on the undistorted image (a pinhole camera), which is exact and keeps the residuals simple.
    The coarse starts (options.coarse_starts) run first, each from `initial`; options.levels then
    start from the pose among them and `initial` whose view resembles the photo most.
    """
    opts = options or RefineOptions()
    t0 = time.perf_counter()
    cam_full, photo_full = working_view(camera, photo_gray, opts.work_side)
    work = _LineFeatures(renderer, cam_full, photo_full, opts)

    def failed(reason: str, **kw) -> Refinement:
        return Refinement(False, reason, None, timings_s={"refine": time.perf_counter() - t0}, **kw)

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="roadreg-edge-levels")
    try:
        coarse = [scale for levels in opts.coarse_starts for scale, _ in levels]
        check = [opts.coarse_check_scale] if coarse else []  # the NCC choice among the coarse starts' ends
        work.prefetch(coarse + check + [scale for scale, _ in opts.levels], pool)
        out = work.run(opts.levels, work.coarse_start(initial.T_cam_from_world.copy()))
    finally:
        pool.shutdown(cancel_futures=True)
    if isinstance(out, str):
        return failed(out)
    T, res, view_normal, field = out
    n_active = work.associate(res, view_normal, field, T, opts.levels[-1][1])
    r, J = res.evaluate(np.zeros(6), T)
    inl = np.abs(r) < opts.inlier_px
    if inl.sum() < max(opts.min_samples, 7):
        return failed(f"only {int(inl.sum())} edge samples fit the photo within {opts.inlier_px} px", samples=n_active)
    rms = float(np.sqrt(np.mean(r[inl] ** 2)))
    uv = res.project(T)[0][res.active]
    sigma_r, sigma_t = sigmas(J[inl], r[inl], uv[inl], max(res.camera.size))
    frac = float(inl.mean())
    timings = {"refine": time.perf_counter() - t0}
    log.info("refine: %d samples, %.0f%% inliers, RMS %.2f px, 1-sigma %.3f deg %.3f m, %.1f s",
             n_active, 100 * frac, rms, sigma_r, sigma_t, timings["refine"])
    return Refinement(True, None, Pose(T), rms, frac, n_active, sigma_r, sigma_t,
                      res.camera.width / camera.width, timings)
