"""What every matcher offers and returns: keypoints with descriptors per image, and index pairs between two
images; and the dense descriptor map of one image that a network gives before keypoints are picked."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from roadreg.sampling import sample_at


@dataclass(frozen=True)
class Features:
    keypoints_px: np.ndarray  # (N, 2) float64 (u, v) in the image they came from, OpenCV pixel centres
    descriptors: np.ndarray  # (N, D) float32, L2-normalised
    scores: np.ndarray  # (N,) float32, detector confidence
    image_size: tuple[int, int] | None = None  # (width, height) of the image; matchers that normalise need it

    def __len__(self) -> int:
        return int(self.keypoints_px.shape[0])

    def select(self, keep: np.ndarray) -> Features:
        return Features(self.keypoints_px[keep], self.descriptors[keep], self.scores[keep], self.image_size)

    def within(self, mask: np.ndarray | None) -> Features:
        """The features whose nearest pixel is True in the (H, W) mask (all of them for None)."""
        if mask is None:
            return self
        h, w = mask.shape
        uv = np.round(self.keypoints_px).astype(int)
        return self.select(mask[np.clip(uv[:, 1], 0, h - 1), np.clip(uv[:, 0], 0, w - 1)])


@dataclass(frozen=True)
class Matches:
    idx0: np.ndarray  # (M,) int64 into the first image's features
    idx1: np.ndarray  # (M,) int64 into the second image's features
    similarity: np.ndarray  # (M,) float32, higher is better

    def __len__(self) -> int:
        return int(self.idx0.shape[0])


class Matcher(Protocol):
    """A matcher (roadreg.match.make_matcher): features of one gray image, matches between two feature sets."""

    def features(self, gray: np.ndarray, mask: np.ndarray | None = None) -> Features:
        """Keypoints of the (H, W) float gray image in [0, 1], only where the (H, W) bool mask is True."""
        ...

    def match(self, f0: Features, f1: Features) -> Matches:
        """Index pairs between f0 and f1."""
        ...


def mutual_nearest(desc0: np.ndarray, desc1: np.ndarray, min_similarity: float = -1.0,
                   max_ratio: float = 1.0) -> Matches:
    """Mutual nearest neighbours by cosine similarity of unit descriptors (N0, D), (N1, D).

    max_ratio < 1 adds Lowe's ratio test on the descriptor distances (best / second best).
    """
    if len(desc0) == 0 or len(desc1) == 0:
        empty = np.zeros(0, np.int64)
        return Matches(empty, empty, np.zeros(0, np.float32))
    sim = desc0 @ desc1.T
    best01 = np.argmax(sim, axis=1)
    best10 = np.argmax(sim, axis=0)
    idx0 = np.arange(len(desc0))
    keep = (best10[best01] == idx0) & (sim[idx0, best01] > min_similarity)
    if max_ratio < 1.0 and sim.shape[1] >= 2:
        top2 = np.partition(-sim, 1, axis=1)[:, :2]
        d_best = np.sqrt(np.maximum(2 + 2 * top2[:, 0], 0))  # unit vectors: |a - b|^2 = 2 - 2 a.b
        d_second = np.sqrt(np.maximum(2 + 2 * top2[:, 1], 0))
        keep &= d_best < max_ratio * d_second
    return Matches(idx0[keep].astype(np.int64), best01[keep].astype(np.int64), sim[idx0[keep], best01[keep]].astype(np.float32))


@dataclass(frozen=True)
class DenseFeatures:
    """A descriptor on every cell of a coarse grid over one image, with its spatial derivatives.

    A cell covers 1 / cells_per_px pixels; cell centres sit as in an area resize, so pixel u lies at
    cell (u + 0.5) * sx - 0.5."""

    feats: np.ndarray  # (h, w, C) float32, L2-normalised per cell
    grad_x: np.ndarray  # (h, w, C) float32, d feats / d cell column (central differences)
    grad_y: np.ndarray  # (h, w, C) float32, d feats / d cell row
    cells_per_px: tuple[float, float]  # (sx, sy)

    @classmethod
    def from_map(cls, feats_chw: np.ndarray, image_size: tuple[int, int]) -> DenseFeatures:
        """From a (C, h, w) network map over an image of image_size (width, height) pixels."""
        f = np.asarray(feats_chw, np.float32)
        f = np.ascontiguousarray((f / np.maximum(np.linalg.norm(f, axis=0, keepdims=True), 1e-6)).transpose(1, 2, 0))
        _, h, w = feats_chw.shape
        return cls(f, np.gradient(f, axis=1), np.gradient(f, axis=0), (w / image_size[0], h / image_size[1]))

    def at(self, uv_px: np.ndarray, grid: np.ndarray | None = None) -> np.ndarray:
        """Bilinear samples (N, C) float32 of `grid` (feats, grad_x or grad_y; feats for None) at image pixels
        (N, 2); descriptors are not renormalised; 0 off the map."""
        grid = self.feats if grid is None else grid
        sx, sy = self.cells_per_px
        mx, my = (uv_px[:, 0] + 0.5) * sx - 0.5, (uv_px[:, 1] + 0.5) * sy - 0.5
        c = grid.shape[2]
        out = np.empty((uv_px.shape[0], c), np.float32)
        for k in range(0, c, 4):  # cv2.remap takes up to 4 channels at a time
            out[:, k:k + 4] = sample_at(np.ascontiguousarray(grid[:, :, k:k + 4]), mx, my).reshape(-1, min(4, c - k))
        return out
