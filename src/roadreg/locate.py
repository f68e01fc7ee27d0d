"""Pixels -> 3D points of the cloud at a registered pose: where a detected vehicle stands, and how far.

The view is rendered at the pose through the camera's own lens; a pixel's point is the
intersection of its exact (sub-pixel) ray with the plane of the surface it shows, fitted
robustly to the rendered points of the 7 x 7 pixels around it, so that positions do not
snap to pixel centres and neither a badly fitted render pixel nor a nearer object in
the window decides them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadreg.camera import Camera
from roadreg.errors import InputError
from roadreg.pose import Pose
from roadreg.render import Renderer

WINDOW_PX = 3  # half side of the window whose rendered points give the surface at a pixel
SEED_DEPTH_M = 0.3  # the centre surface: the 3 x 3 centre points within this depth of the pixel's own
SURFACE_TOL_M = 0.03  # window points this close to the centre surface belong to it (range noise 1-3 cm)


@dataclass(frozen=True)
class Located:
    pixel: tuple[float, float]
    xyz_world: np.ndarray | None  # (3,) float64; None where the cloud shows nothing near the pixel
    distance_m: float | None  # from the camera centre
    ground_distance_m: float | None  # horizontal (perpendicular to up) distance from the camera centre


def locate(renderer: Renderer, camera: Camera, pose: Pose, pixels_uv: np.ndarray,
           up_world: np.ndarray = (0.0, 0.0, 1.0)) -> list[Located]:
    """3D points (world frame) seen through pixels (N, 2) of the camera at pose (T_cam_from_world)."""
    uv = np.asarray(pixels_uv, np.float64).reshape(-1, 2)
    outside = (uv[:, 0] < -0.5) | (uv[:, 1] < -0.5) | (uv[:, 0] > camera.width - 0.5) | (uv[:, 1] > camera.height - 0.5)
    if outside.any():
        u, v = uv[np.argmax(outside)]
        raise InputError(f"pixel ({u:g}, {v:g}) lies outside the {camera.width}x{camera.height} image")
    view = renderer.render(camera, pose)
    rays = camera.unproject(uv)
    up = np.asarray(up_world, np.float64) / np.linalg.norm(up_world)
    centre = pose.centre_world
    out = []
    for (u, v), ray in zip(uv, rays):
        plane = _surface_near(view, u, v, pose)
        if plane is None:
            out.append(Located((float(u), float(v)), None, None, None))
            continue
        q, n = plane
        den = float(n @ ray)
        s = float(n @ q) / den if abs(den) > 0.087 else float(np.linalg.norm(q))  # edge-on: the surface's range
        xyz = pose.R.T @ (ray * s - pose.t)
        d = xyz - centre
        out.append(Located((float(u), float(v)), xyz, float(np.linalg.norm(d)), float(np.linalg.norm(d - (d @ up) * up))))
    return out


def _surface_near(view, u: float, v: float, pose: Pose) -> tuple[np.ndarray, np.ndarray] | None:
    """The plane (point, unit normal; camera frame) of the surface the pixel (u, v) shows, from the rendered
    points of the window around it: fitted first to the 3 x 3 centre pixels at the pixel's own depth, then grown over the
    window's points that lie on it. A few render pixels carry plane-fit outliers (up to tens of cm on oblique
    ground), and a nearer object may fill part of the window (a car below a cone): neither may decide."""
    h, w = view.valid.shape
    cx, cy = int(round(u)), int(round(v))
    y0, y1, x0, x1 = max(0, cy - WINDOW_PX), min(h, cy + WINDOW_PX + 1), max(0, cx - WINDOW_PX), min(w, cx + WINDOW_PX + 1)
    ok = view.valid[y0:y1, x0:x1]
    if ok.sum() < 3:
        return None
    yy, xx = np.mgrid[y0:y1, x0:x1]
    pts = view.xyz_world[y0:y1, x0:x1][ok] @ pose.R.T + pose.t
    ring = np.maximum(np.abs(yy[ok] - cy), np.abs(xx[ok] - cx))
    z_centre = pts[np.argmin(ring), 2]  # the depth the pixel itself (or its nearest rendered pixel) shows
    keep = (ring <= 1) & (np.abs(pts[:, 2] - z_centre) <= SEED_DEPTH_M)
    if keep.sum() < 3:
        keep = np.abs(pts[:, 2] - z_centre) <= SEED_DEPTH_M
    if keep.sum() < 3:
        return None
    for _ in range(4):
        c = pts[keep].mean(axis=0)
        n = np.linalg.svd(pts[keep] - c)[2][2]
        resid = np.abs((pts - c) @ n)
        grown = resid <= max(3.0 * 1.4826 * float(np.median(resid[keep])), SURFACE_TOL_M)
        if grown.sum() < 3:
            break
        keep = grown
    return c, n


