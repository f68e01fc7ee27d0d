"""The photo's edges as a lookup field: for any pixel, the nearest edge's local line (point, normal).

Built once per photo (distance transforms with nearest-edge labels, plus a line fitted to the
edge pixels around every edge pixel), so that associating N projected samples is O(N). With
direction bins, each bin has its own transform over the edges running near its direction, so a
sample finds the nearest edge that runs like it rather than the nearest edge of any direction.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class EdgeField:
    nearest: np.ndarray  # (B, H, W) int32 index of the nearest edge pixel of direction bin b; -1 where none
    pixel: np.ndarray  # (E, 2) float64 the edge pixels (u, v)
    point: np.ndarray  # (E, 2) float64 centroid of the edge pixels around each edge pixel (u, v)
    normal: np.ndarray  # (E, 2) float64 unit normal of the line fitted there
    straightness: np.ndarray  # (E,) in [0, 1]: 1 for a clean line, 0 for a blob

    oriented: bool = False  # normals point from dark to bright (bins then span 360 deg, not 180)

    @property
    def bins(self) -> int:
        return self.nearest.shape[0]

    @property
    def period_deg(self) -> float:
        return 360.0 if self.oriented else 180.0

    @staticmethod
    def from_mask(mask: np.ndarray, window_px: int = 7, bins: int = 1, bin_width_deg: float = 25.0,
                  gradient: np.ndarray | None = None) -> EdgeField:
        """Fit lines over `window_px` x `window_px` neighbourhoods of the edge pixels of `mask` (H, W) bool.

        gradient: (H, W, 2) of the image (edges_and_gradient); each normal is then turned to point along it, so
        that an edge from dark to bright and one from bright to dark are told apart.
        bins > 1: bin b (normal direction b * period / bins) holds the edge pixels whose normal lies within
        bin_width_deg of it; the bins overlap so that no direction falls between two.
        """
        h, w = mask.shape
        rows, cols, centroid, normal, straight = _fit_lines(mask, window_px, gradient)
        period = 180.0 if gradient is None else 360.0
        if bins == 1:
            members = [np.ones(rows.size, bool)]
        else:
            angle = direction_deg(normal, period)
            members = [_angle_between(angle, b * period / bins, period) <= bin_width_deg for b in range(bins)]
        with ThreadPoolExecutor(max_workers=min(len(members), os.cpu_count() or 1)) as pool:  # OpenCV frees the GIL
            nearest = np.stack(list(pool.map(
                lambda sel: _nearest_labels(rows[sel], cols[sel], np.flatnonzero(sel), (h, w)), members)))
        return EdgeField(nearest, np.stack([cols, rows], 1).astype(np.float64), centroid, normal, straight,
                         gradient is not None)

    def lookup(self, uv_px: np.ndarray, normal: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For pixels (N, 2): line point q0 (N, 2), normal (N, 2), distance (N,) to the edge pixel, straightness
        (N,); with `normal` (N, 2) given and direction bins, the nearest edge of the bin of that direction.
        Rows outside the image or without an edge get distance inf."""
        _, h, w = self.nearest.shape
        n = uv_px.shape[0]
        if self.point.shape[0] == 0:  # an image without edges: nothing is near anything
            return np.zeros((n, 2)), np.tile([1.0, 0.0], (n, 1)), np.full(n, np.inf), np.zeros(n)
        col = np.round(uv_px[:, 0]).astype(np.int64)
        row = np.round(uv_px[:, 1]).astype(np.int64)
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h) & np.all(np.isfinite(uv_px), axis=1)
        c, r = np.where(inside, col, 0), np.where(inside, row, 0)
        if normal is None or self.bins == 1:
            b = np.zeros(n, np.int64)
        else:
            step = self.period_deg / self.bins
            b = np.round(direction_deg(normal, self.period_deg) / step).astype(np.int64) % self.bins
        idx = self.nearest[b, r, c]
        found = inside & (idx >= 0)
        idx = np.maximum(idx, 0)
        dist = np.where(found, np.hypot(*(np.where(found[:, None], uv_px, 0.0) - self.pixel[idx]).T), np.inf)
        return self.point[idx], self.normal[idx], dist, self.straightness[idx]


def edge_normals(mask: np.ndarray, uv_px: np.ndarray, window_px: int = 7, gradient: np.ndarray | None = None
                 ) -> np.ndarray:
    """(N, 2) unit normals of the lines fitted at the edge pixels uv_px (N, 2) of `mask` (H, W) bool, turned along
    `gradient` when given: EdgeField's lines without its distance transforms."""
    rows, cols, _, normal, _ = _fit_lines(mask, window_px, gradient)
    index = np.full(mask.shape, -1, np.int64)
    index[rows, cols] = np.arange(rows.size)
    at = index[uv_px[:, 1].astype(np.int64), uv_px[:, 0].astype(np.int64)]
    if np.any(at < 0):
        raise ValueError("edge_normals: some pixels are not edge pixels of the mask")
    return normal[at]


def _fit_lines(mask: np.ndarray, window_px: int, gradient: np.ndarray | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows, cols of the edge pixels, and for each the centroid (u, v), unit normal and straightness in [0, 1] of
    the edge pixels in the window_px x window_px window around it; normals along `gradient` when given."""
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
    normal = np.stack([nu, nv], 1)
    if gradient is not None:
        g = gradient[rows, cols].astype(np.float64)
        normal *= np.where(np.einsum("ij,ij->i", normal, g) < 0, -1.0, 1.0)[:, None]
    return rows, cols, np.stack([mu_u, mu_v], 1), normal, np.clip(straight, 0.0, 1.0)


def direction_deg(normal: np.ndarray, period_deg: float = 180.0) -> np.ndarray:
    """The direction of normals (N, 2) in [0, period) deg; with period 180 a normal and its opposite are one."""
    return np.mod(np.degrees(np.arctan2(normal[:, 1], normal[:, 0])), period_deg)


def _angle_between(a_deg: np.ndarray, b_deg: float, period_deg: float) -> np.ndarray:
    return np.abs(np.mod(a_deg - b_deg + period_deg / 2, period_deg) - period_deg / 2)


def _nearest_labels(rows: np.ndarray, cols: np.ndarray, index: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) int32: for every pixel, index[k] of the nearest of the pixels (rows[k], cols[k]); -1 if none."""
    if rows.size == 0:
        return np.full(shape, -1, np.int32)
    seeds = np.ones(shape, np.uint8)
    seeds[rows, cols] = 0
    _, labels = cv2.distanceTransformWithLabels(seeds, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    # labels number the zero pixels (the seeds) in scan order, as np.nonzero lists them
    labels -= 1
    return np.take(index.astype(np.int32), labels)
