"""2D-3D correspondences from a rendered view and robust PnP (USAC/MAGSAC, then Levenberg-Marquardt)."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.match import Features, Matches
from roadreg.pose import Pose
from roadreg.render import Renderer, RenderOptions, RenderResult
from roadreg.render.fill import fill_holes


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


def view_correspondences(renderer: Renderer, camera: Camera, pose: Pose, options: RenderOptions, matcher,
                         photo: Features) -> tuple[np.ndarray, np.ndarray, RenderResult]:
    """Render at `pose` (T_cam_from_world) and match the view to the photo's features: photo pixels (M, 2), the
    world points (M, 3) the view shows there, and the view."""
    view = renderer.render(camera, pose, options)
    feats = matcher.features(fill_holes(view.gray, view.valid), view.valid)
    return correspondences(photo, feats, matcher.match(photo, feats), view) + (view,)


def solve_pnp(uv_px: np.ndarray, xyz_world: np.ndarray, camera: Camera, origin_world: np.ndarray,
              threshold_px: float) -> PnPResult:
    """Robust PnP of photo pixels (M, 2) on world points (M, 3) seen by `camera` (its distortion included)."""
    m = uv_px.shape[0]
    if m < 6:
        return PnPResult(False, f"only {m} matches with a 3D point (PnP needs 6)", None, matches=m)
    obj = np.ascontiguousarray(xyz_world - origin_world)  # metres near zero: well-conditioned
    img = np.ascontiguousarray(uv_px, dtype=np.float64)
    dist = camera.dist if camera.dist.size else None
    params = cv2.UsacParams()
    params.threshold = float(threshold_px)
    params.confidence = 0.9999
    params.maxIterations = 10000
    params.score = cv2.SCORE_METHOD_MAGSAC
    params.loMethod = cv2.LOCAL_OPTIM_SIGMA
    params.sampler = cv2.SAMPLING_UNIFORM
    try:
        # this overload also returns the camera matrix, so it needs a writable copy
        ok, _, rvec, tvec, inl = cv2.solvePnPRansac(obj, img, camera.K.copy(), dist, params=params)
    except cv2.error as exc:
        return PnPResult(False, f"PnP failed ({str(exc).splitlines()[0][:80]})", None, matches=m)
    if not ok or inl is None or len(inl) < 6:
        return PnPResult(False, "robust PnP found no consistent pose", None, matches=m)
    inl = inl.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(obj[inl], img[inl], camera.K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, camera.K, dist)
    err = np.linalg.norm(proj.reshape(-1, 2) - img, axis=1)
    R = cv2.Rodrigues(rvec)[0]
    in_front = (obj @ R.T + tvec.ravel())[:, 2] > 0
    inl = np.flatnonzero((err < threshold_px) & in_front)
    if inl.size < 6:
        return PnPResult(False, "the refined pose keeps fewer than 6 inliers", None, matches=m)
    hull = cv2.convexHull(img[inl].astype(np.float32))
    spread = float(cv2.contourArea(hull)) / (camera.width * camera.height)
    rmse = float(np.sqrt(np.mean(err[inl] ** 2)))
    T_cam_from_local = Pose.from_rvec_tvec(rvec.ravel(), tvec.ravel()).T_cam_from_world
    T_local_from_world = np.eye(4)
    T_local_from_world[:3, 3] = -np.asarray(origin_world, np.float64)
    return PnPResult(True, None, Pose(T_cam_from_local @ T_local_from_world), int(inl.size), spread, rmse, m)
