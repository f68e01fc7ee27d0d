"""Refinement by pooled views: the 2D-3D matches of several views rendered around the pose, one robust PnP.

For a cloud without colour or intensity the views are shaded from geometry, which shares no
intensities with the photo, so the photometric alignment has nothing to align. Matches still
work across that gap, but one view's PnP pose scatters by about a degree (cross-modal keypoints
a few pixels off, some 50 inliers). Views rendered at poses jittered around the estimate show
the same structure with other keypoints; pooled, their hundreds of inliers average the scatter
down: on hku-mlcc from 1 deg / 0.2 m off, one view's PnP ends 1.34 deg off on average (640 px), 12
pooled views at 1280 px 0.39 deg; whole registration's median went from 1.13 to 0.41 deg
(benchmarks/RESULTS.md, stop 11). The pooled matches leave a flat valley of poses that explain
them about equally well, so the robust PnP runs several times (options.views_pnp_runs) and the
consenting runs' poses are averaged (stop 20). From a start several degrees off the views still
find the truth, though not always in one round: a PnP that moves the pose far starts another
round around its pose until one moves it little (options.views_rounds, stop 30). What the
pooled keypoints leave is a bias of each case (stop 17), so by default (options.views_features)
the PnP's pose is then aligned by the view's dense descriptors, which do not depend on where
keypoints sit (roadreg.refine.features).
"""
from __future__ import annotations

import logging
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np

from roadreg.camera import Camera
from roadreg.errors import ModelError
from roadreg.initial.pnp import PnPResult, solve_pnp, view_correspondences
from roadreg.match import make_matcher
from roadreg.match.base import Features, Matcher
from roadreg.pose import Pose
from roadreg.refine.features import refine_features
from roadreg.refine.geometry import moved, sigmas
from roadreg.refine.options import RefineOptions
from roadreg.refine.report import Refinement
from roadreg.render import Renderer

log = logging.getLogger(__name__)


def jittered_poses(initial: Pose, count: int, sigma_m: float, sigma_deg: float, seed: int) -> list[Pose]:
    """`initial` and count - 1 poses around it, each perturbed (camera frame) by N(0, sigma) per axis."""
    rng = np.random.default_rng(seed)
    out = [initial]
    for _ in range(count - 1):
        xi = np.r_[rng.normal(size=3) * sigma_m, rng.normal(size=3) * np.radians(sigma_deg)]
        out.append(initial.perturbed(xi))
    return out


def reprojection_jacobian(T_cam_from_world: np.ndarray, xyz_world: np.ndarray, camera: Camera) -> np.ndarray:
    """(2N, 6) Jacobian of the pinhole pixels of world points (N, 3) under T <- exp(rho, phi) T."""
    xc = xyz_world @ T_cam_from_world[:3, :3].T + T_cam_from_world[:3, 3]
    x, y, z = xc[:, 0], xc[:, 1], xc[:, 2]
    zero = np.zeros_like(z)
    g_u = np.stack([camera.fx / z, zero, -camera.fx * x / z**2], 1)  # d u / d X_cam
    g_v = np.stack([zero, camera.fy / z, -camera.fy * y / z**2], 1)
    # d X_cam = rho + phi x X_cam, so d u = g . rho + phi . (X_cam x g)
    rows = [np.concatenate([g, np.cross(xc, g)], 1) for g in (g_u, g_v)]
    return np.stack(rows, 1).reshape(-1, 6)


def _pooled_round(renderer: Renderer, cam: Camera, matcher: Matcher, photo_features: Features, centre: Pose,
                  threshold_px: float, opts: RefineOptions) -> tuple[PnPResult, np.ndarray, np.ndarray]:
    """One round: opts.views views at and around `centre` (T_cam_from_world), their matches with the photo pooled,
    one robust PnP. Returns the PnP, the photo pixels (M, 2) and the world points (M, 3) of the pooled matches."""
    poses = jittered_poses(centre, opts.views, opts.views_jitter_m, opts.views_jitter_deg, opts.seed)
    with ThreadPoolExecutor(max_workers=min(len(poses), os.cpu_count() or 1)) as pool:
        # rendering, the matcher's network and OpenCV release the GIL; every view at once on the GPU machine's 16
        # cores (12 instead of 8: hku-mlcc's refinement 1.87 -> 1.75 s there, benchmarks/RESULTS.md, stop 30)
        found = list(pool.map(lambda p: view_correspondences(renderer, cam, p, opts.render, matcher, photo_features),
                              poses))
    uv = np.concatenate([f[0] for f in found])
    xyz = np.concatenate([f[1] for f in found])
    return solve_pnp(uv, xyz, cam, renderer.cloud.origin, threshold_px, opts.views_pnp_runs), uv, xyz


def refine_views(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
                 options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) by one robust PnP on the matches of options.views views rendered
    at and around it, against the photo (H, W) float gray in [0, 1] seen by `camera` (distortion included); a
    PnP that moves the pose further than options.views_settle_deg / views_settle_m starts another round from its
    pose, up to options.views_rounds in all."""
    opts = options or RefineOptions()
    t0 = time.perf_counter()
    photo, cam = camera.fit_image(np.asarray(photo_gray, np.float32), opts.work_side)
    matcher = make_matcher(opts.views_matcher)
    photo_features = matcher.features(photo)
    threshold = opts.views_ransac_px * max(cam.size) / 1280.0
    centre = initial
    for rounds in range(1, opts.views_rounds + 1):
        pnp, uv, xyz = _pooled_round(renderer, cam, matcher, photo_features, centre, threshold, opts)
        which = "pooled views" if rounds == 1 else f"pooled views, round {rounds}"
        timings = {"refine": time.perf_counter() - t0}
        if not pnp.success:
            return Refinement(False, f"{which}: {pnp.reason}", None, rounds=rounds, timings_s=timings)
        if pnp.inliers < opts.views_min_inliers:
            return Refinement(False, f"{which}: only {pnp.inliers} PnP inliers of {uv.shape[0]} matches "
                              f"(need {opts.views_min_inliers})", None, samples=pnp.inliers, rounds=rounds,
                              timings_s=timings)
        d_rot, d_pos = moved(pnp.pose.T_cam_from_world, centre.T_cam_from_world)
        log.info("%s: %d views, %d of %d matches inliers, RMS %.2f px, moved %.3f deg %.3f m, %.1f s", which,
                 opts.views, pnp.inliers, uv.shape[0], pnp.rmse_px, d_rot, d_pos, timings["refine"])
        if d_rot <= opts.views_settle_deg and d_pos <= opts.views_settle_m:
            break
        if rounds == opts.views_rounds:
            # a pose that each round moves on is no answer, and the first round's move speaks against the start
            return Refinement(False, f"{which}: the pose does not settle: the round moved it {d_rot:.1f} deg / "
                              f"{d_pos:.2f} m (settled: within {opts.views_settle_deg} deg / {opts.views_settle_m} m)",
                              None, samples=pnp.inliers, rounds=rounds, left_start=True, timings_s=timings)
        centre = pnp.pose
    T = pnp.pose.T_cam_from_world
    proj, _ = cam.project(xyz @ T[:3, :3].T + T[:3, 3])
    inl = np.linalg.norm(proj - uv, axis=1) < threshold
    # the Jacobian's rows are (u, v) per pair
    sigma_r, sigma_t = sigmas(reprojection_jacobian(T, xyz[inl], cam), (proj - uv)[inl].ravel(),
                              np.repeat(uv[inl], 2, axis=0), max(cam.size))
    started_from = None if rounds == 1 else centre
    pooled = Refinement(True, None, pnp.pose, pnp.rmse_px, pnp.inliers / max(uv.shape[0], 1), pnp.inliers,
                        sigma_r, sigma_t, cam.width / camera.width, timings, rounds=rounds, started_from=started_from)
    if not opts.views_features:
        return pooled
    try:
        aligned = refine_features(renderer, camera, photo_gray, pnp.pose, opts)
    except ModelError as exc:  # the pooled views fall back to other matchers without XFeat; so does this
        log.warning("pooled views: no feature-metric alignment without XFeat (%s); the PnP pose stands", exc)
        return pooled
    if not aligned.success:
        log.info("pooled views: the feature-metric alignment failed (%s); the PnP pose stands", aligned.reason)
        return pooled
    # the alignment's own 1-sigma sees neither the case's bias nor which local optimum it ended in: on hku-mlcc
    # the errors were 6-59 times its rotation sigma and 30-300 times its centre sigma, against 1.6-9.4 times the
    # pooled PnP's (benchmarks/RESULTS.md, stops 18 and 19), so the larger of the two is reported
    return replace(aligned, sigma_rot_deg=max(aligned.sigma_rot_deg, pooled.sigma_rot_deg),
                   sigma_trans_m=max(aligned.sigma_trans_m, pooled.sigma_trans_m), rounds=rounds,
                   started_from=started_from,
                   timings_s={"refine": time.perf_counter() - t0, "features": aligned.timings_s["refine"]})
