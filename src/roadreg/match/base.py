"""What every matcher returns: keypoints with descriptors per image, and index pairs between two images."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
