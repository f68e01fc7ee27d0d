"""Filling the empty pixels of a rendered view, so that matchers do not see the holes as texture."""
from __future__ import annotations

import cv2
import numpy as np


def fill_holes(gray: np.ndarray, valid: np.ndarray, sigma_px: float = 2.0) -> np.ndarray:
    """(H, W) float32: rendered pixels kept, empty ones near them set to the Gaussian-weighted mean
    of their rendered neighbours (normalised convolution); empty pixels far from any stay 0."""
    v = valid.astype(np.float32)
    weight = cv2.GaussianBlur(v, (0, 0), sigma_px)
    total = cv2.GaussianBlur(np.where(valid, gray, 0.0).astype(np.float32), (0, 0), sigma_px)
    smooth = np.divide(total, weight, out=np.zeros_like(total), where=weight > 0.05)
    return np.where(valid, gray, smooth).astype(np.float32)
