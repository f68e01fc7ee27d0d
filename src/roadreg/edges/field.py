"""The photo's edges as a lookup field: for any pixel, the nearest edge's local line (point, normal).

Built once per photo (distance transform with nearest-edge labels, plus a line fitted to the
edge pixels around every edge pixel), so that associating N projected samples is O(N).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class EdgeField:
    distance: np.ndarray  # (H, W) float32 distance (px) to the nearest edge pixel
    nearest: np.ndarray  # (H, W) int32 index of that edge pixel into `point` / `normal`
    point: np.ndarray  # (E, 2) float64 centroid of the edge pixels around each edge pixel (u, v)
    normal: np.ndarray  # (E, 2) float64 unit normal of the line fitted there
    straightness: np.ndarray  # (E,) in [0, 1]: 1 for a clean line, 0 for a blob

    @staticmethod
    def from_mask(mask: np.ndarray, window_px: int = 7) -> EdgeField:
        """Fit lines over `window_px` x `window_px` neighbourhoods of the edge pixels of `mask` (H, W) bool."""
        h, w = mask.shape
        m = mask.astype(np.float32)
        v, u = np.mgrid[0:h, 0:w].astype(np.float32)
        k = (window_px, window_px)
        box = lambda a: cv2.boxFilter(a, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
        n = box(m)
        su, sv = box(m * u), box(m * v)
        suu, svv, suv = box(m * u * u), box(m * v * v), box(m * u * v)
        rows, cols = np.nonzero(mask)
        cnt = n[rows, cols].astype(np.float64)
        mu_u, mu_v = su[rows, cols] / cnt, sv[rows, cols] / cnt
        cuu = suu[rows, cols] / cnt - mu_u**2
        cvv = svv[rows, cols] / cnt - mu_v**2
        cuv = suv[rows, cols] / cnt - mu_u * mu_v
        # smallest eigenvector of [[cuu, cuv], [cuv, cvv]] is the line normal
        half_tr = 0.5 * (cuu + cvv)
        disc = np.sqrt(np.maximum(0.25 * (cuu - cvv) ** 2 + cuv**2, 0.0))
        lam_small, lam_big = half_tr - disc, half_tr + disc
        nu, nv = cuv, lam_small - cuu
        flat = np.hypot(nu, nv) < 1e-9
        nu = np.where(flat, lam_small - cvv, nu)
        nv = np.where(flat, cuv, nv)
        norm = np.hypot(nu, nv)
        degenerate = norm < 1e-9
        nu = np.where(degenerate, 1.0, nu / np.where(degenerate, 1.0, norm))
        nv = np.where(degenerate, 0.0, nv / np.where(degenerate, 1.0, norm))
        straight = np.where(lam_big > 0, 1.0 - lam_small / np.maximum(lam_big, 1e-12), 0.0)
        index = np.full((h, w), -1, np.int32)
        index[rows, cols] = np.arange(rows.size, dtype=np.int32)
        dist, labels = cv2.distanceTransformWithLabels((~mask).astype(np.uint8), cv2.DIST_L2, 5,
                                                       labelType=cv2.DIST_LABEL_PIXEL)
        # labels number the zero pixels (the edges) in scan order, as np.nonzero lists them
        nearest = (labels - 1).astype(np.int32)
        return EdgeField(dist.astype(np.float32), nearest, np.stack([mu_u, mu_v], 1), np.stack([nu, nv], 1),
                         np.clip(straight, 0.0, 1.0))

    def lookup(self, uv_px: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For pixels (N, 2): line point q0 (N, 2), normal (N, 2), distance (N,), straightness (N,); rows
        outside the image get distance inf."""
        h, w = self.distance.shape
        if self.point.shape[0] == 0:  # an image without edges: nothing is near anything
            n = uv_px.shape[0]
            return np.zeros((n, 2)), np.tile([1.0, 0.0], (n, 1)), np.full(n, np.inf), np.zeros(n)
        col = np.round(uv_px[:, 0]).astype(np.int64)
        row = np.round(uv_px[:, 1]).astype(np.int64)
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h) & np.all(np.isfinite(uv_px), axis=1)
        c, r = np.where(inside, col, 0), np.where(inside, row, 0)
        idx = self.nearest[r, c]
        dist = np.where(inside & (idx >= 0), self.distance[r, c], np.inf)
        idx = np.maximum(idx, 0)
        return self.point[idx], self.normal[idx], dist, self.straightness[idx]
