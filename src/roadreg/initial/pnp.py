"""2D-3D correspondences from a rendered view and robust PnP (USAC/MAGSAC, then Levenberg-Marquardt)."""
from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.match import Features, Matcher, Matches
from roadreg.pose import Pose, mean_pose
from roadreg.render import Renderer, RenderOptions, RenderResult
from roadreg.render.fill import fill_holes


CONSENSUS = 0.9  # runs of solve_pnp averaged: those with this fraction of the best run's inliers at least


@dataclass(frozen=True)
class PnPResult:
    success: bool
    reason: str | None
    pose: Pose | None  # T_cam_from_world
    inliers: int = 0
    spread: float = 0.0  # inlier convex hull area / image area
    rmse_px: float = float("inf")  # inlier reprojection RMS
    matches: int = 0


def correspondences(photo: Features, view_features: Features, matches: Matches,
                    view: RenderResult) -> tuple[np.ndarray, np.ndarray]:
    """Photo pixels (M, 2) and the world points (M, 3) float64 the view shows at the matched keypoints."""
    uv_view = view_features.keypoints_px[matches.idx1]
    col = np.clip(np.round(uv_view[:, 0]).astype(int), 0, view.valid.shape[1] - 1)
    row = np.clip(np.round(uv_view[:, 1]).astype(int), 0, view.valid.shape[0] - 1)
    ok = view.valid[row, col]
    return photo.keypoints_px[matches.idx0][ok], view.xyz_world[row[ok], col[ok]]


def view_correspondences(renderer: Renderer, camera: Camera, pose: Pose, options: RenderOptions, matcher: Matcher,
                         photo: Features) -> tuple[np.ndarray, np.ndarray, RenderResult]:
    """Render at `pose` (T_cam_from_world) and match the view to the photo's features: photo pixels (M, 2), the
    world points (M, 3) the view shows there, and the view."""
    view = renderer.render(camera, pose, options)
    return match_view(view, matcher, photo) + (view,)


def match_view(view: RenderResult, matcher: Matcher, photo: Features) -> tuple[np.ndarray, np.ndarray]:
    """The view's features matched to the photo's: photo pixels (M, 2) and the world points (M, 3) the view
    shows there."""
    feats = matcher.features(fill_holes(view.gray, view.valid), view.valid)
    return correspondences(photo, feats, matcher.match(photo, feats), view)


def solve_pnp(uv_px: np.ndarray, xyz_world: np.ndarray, camera: Camera, origin_world: np.ndarray,
              threshold_px: float, runs: int = 1) -> PnPResult:
    """Robust PnP of photo pixels (M, 2) on world points (M, 3) seen by `camera` (its distortion included).

    With runs > 1, RANSAC runs that often from other random states; the poses of the runs that keep at least
    CONSENSUS of the best run's inliers are averaged. Cross-modal matches leave a flat valley of poses that
    explain them about equally well: RANSAC's pick in it changes with the order of the matches (0.46-1.00
    deg off on one hku-mlcc case at 686-720 inliers), and the mean lies nearer its middle."""
    m = uv_px.shape[0]
    if m < 6:
        return PnPResult(False, f"only {m} matches with a 3D point (PnP needs 6)", None, matches=m)
    obj = np.ascontiguousarray(xyz_world - origin_world)  # metres near zero: well-conditioned
    img = np.ascontiguousarray(uv_px, dtype=np.float64)
    solver_img, solver_K, dist = _solver_pixels(camera, img)
    found, reason = [], None
    for run in _each_state(lambda state: _ransac_lm(obj, img, solver_img, solver_K, dist, camera, threshold_px, state),
                           runs):
        if isinstance(run, str):
            reason = run
        else:
            found.append(run)
    if not found:
        return PnPResult(False, reason, None, matches=m)
    best = max(inl.size for _, inl in found)
    T_cam_from_local = mean_pose([pose for pose, inl in found if inl.size >= CONSENSUS * best]).T_cam_from_world
    inl, err = _inliers(obj, img, camera, T_cam_from_local, threshold_px)
    if inl.size < 6:
        return PnPResult(False, "the refined pose keeps fewer than 6 inliers", None, matches=m)
    hull = cv2.convexHull(img[inl].astype(np.float32))
    spread = float(cv2.contourArea(hull)) / (camera.width * camera.height)
    rmse = float(np.sqrt(np.mean(err[inl] ** 2)))
    T_local_from_world = np.eye(4)
    T_local_from_world[:3, 3] = -np.asarray(origin_world, np.float64)
    return PnPResult(True, None, Pose(T_cam_from_local @ T_local_from_world), int(inl.size), spread, rmse, m)


def _each_state(solve: Callable[[int], object], runs: int) -> list:
    """solve(state) for states 0..runs-1, in order; the runs in threads (OpenCV releases the GIL, and each run's
    random state is its own, so the results are those of one run after another)."""
    if runs == 1:
        return [solve(0)]
    with ThreadPoolExecutor(max_workers=min(runs, os.cpu_count() or 1)) as pool:
        return list(pool.map(solve, range(runs)))


def _solver_pixels(camera: Camera, uv_px: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The pixels, camera matrix and distortion that OpenCV's PnP solvers take for `camera`: its own for a pinhole
    camera; for a fisheye (whose model those solvers do not know) the pixels undistorted onto the pinhole camera
    of the same focal lengths and principal point, with no distortion."""
    if camera.model != "fisheye":
        return uv_px, camera.K, (camera.dist if camera.dist.size else None)
    K = np.array([[camera.fx, 0.0, camera.cx], [0.0, camera.fy, camera.cy], [0.0, 0.0, 1.0]])
    rays = camera.unproject(uv_px)
    # rays at 84 deg or more off the axis have no useful pinhole pixel; put them far away, where RANSAC drops them
    z = np.where(rays[:, 2] > 0.1, rays[:, 2], np.nan)
    xy = np.nan_to_num(rays[:, :2] / z[:, None], nan=1e6)
    return np.ascontiguousarray(xy * [camera.fx, camera.fy] + [camera.cx, camera.cy]), K, None


def _ransac_lm(obj: np.ndarray, img: np.ndarray, solver_img: np.ndarray, solver_K: np.ndarray, dist: np.ndarray | None,
               camera: Camera, threshold_px: float, state: int) -> tuple[Pose, np.ndarray] | str:
    """One USAC/MAGSAC run from random state `state` on the solver's pixels (`_solver_pixels`), then
    Levenberg-Marquardt on its inliers: the pose (T_cam_from_local) and the indices of the points that `camera`
    projects within the threshold of img, or why it failed."""
    params = cv2.UsacParams()
    params.threshold = float(threshold_px)
    params.confidence = 0.9999
    params.maxIterations = 10000
    params.score = cv2.SCORE_METHOD_MAGSAC
    params.loMethod = cv2.LOCAL_OPTIM_SIGMA
    params.sampler = cv2.SAMPLING_UNIFORM
    params.randomGeneratorState = state
    try:
        # this overload also returns the camera matrix, so it needs a writable copy
        ok, _, rvec, tvec, inl = cv2.solvePnPRansac(obj, solver_img, solver_K.copy(), dist, params=params)
    except cv2.error as exc:
        return f"PnP failed ({str(exc).splitlines()[0][:80]})"
    if not ok or inl is None or len(inl) < 6:
        return "robust PnP found no consistent pose"
    inl = inl.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(obj[inl], solver_img[inl], solver_K, dist, rvec, tvec)
    pose = Pose.from_rvec_tvec(rvec.ravel(), tvec.ravel())
    return pose, _inliers(obj, img, camera, pose.T_cam_from_world, threshold_px)[0]


def _inliers(obj: np.ndarray, img: np.ndarray, camera: Camera, T: np.ndarray,
             threshold_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the points in front of the camera T (T_cam_from_local) that project within the threshold, and
    every point's reprojection error (px; NaN behind the camera)."""
    uv, _ = camera.project(obj @ T[:3, :3].T + T[:3, 3])
    err = np.linalg.norm(uv - img, axis=1)
    with np.errstate(invalid="ignore"):
        return np.flatnonzero(err < threshold_px), err
