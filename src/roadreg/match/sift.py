"""OpenCV SIFT with RootSIFT descriptors, ratio test and mutual check: fast, for small modality gaps."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from roadreg.match.base import Features, Matches, mutual_nearest


@dataclass(frozen=True)
class SiftMatcher:
    max_keypoints: int = 4000
    ratio: float = 0.85  # Lowe's ratio on descriptor distances
    name: str = "sift"

    def features(self, gray: np.ndarray, mask: np.ndarray | None = None) -> Features:
        """SIFT keypoints and RootSIFT descriptors of a (H, W) float image in [0, 1]."""
        img = np.clip(np.round(np.asarray(gray, np.float32) * 255), 0, 255).astype(np.uint8)
        sift = cv2.SIFT_create(nfeatures=self.max_keypoints)
        kps, desc = sift.detectAndCompute(img, None if mask is None else mask.astype(np.uint8) * 255)
        if desc is None or not kps:
            return Features(np.zeros((0, 2)), np.zeros((0, 128), np.float32), np.zeros(0, np.float32))
        desc = np.sqrt(desc / np.maximum(desc.sum(axis=1, keepdims=True), 1e-12))  # RootSIFT: Hellinger kernel
        desc /= np.maximum(np.linalg.norm(desc, axis=1, keepdims=True), 1e-12)
        uv = np.array([k.pt for k in kps], np.float64)
        return Features(uv, desc.astype(np.float32), np.array([k.response for k in kps], np.float32))

    def match(self, f0: Features, f1: Features) -> Matches:
        return mutual_nearest(f0.descriptors, f1.descriptors, max_ratio=self.ratio)
