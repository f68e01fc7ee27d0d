"""Interpolated values of an image at many scattered pixel positions (cv2.remap, any count)."""
from __future__ import annotations

import cv2
import numpy as np

ROW = 1024  # cv2.remap needs maps under 32767 px a side: N positions are laid out as rows of this many


def sample_at(image: np.ndarray, x: np.ndarray, y: np.ndarray, interpolation: int = cv2.INTER_LINEAR,
              border: int = cv2.BORDER_CONSTANT, border_value: float = 0.0) -> np.ndarray:
    """image (H, W) or (H, W, C<=4) sampled at pixel positions x, y (N,) (pixel centres at integers):
    (N,) or (N, C) in the image's dtype. Positions outside take `border` (cv2 border mode) with `border_value`."""
    x = np.asarray(x, np.float32).ravel()
    n = x.size
    if n == 0:
        return np.empty((0,) + image.shape[2:], image.dtype)
    rows = -(-n // ROW)
    pad = rows * ROW - n
    mx = np.pad(x, (0, pad)).reshape(rows, ROW)
    my = np.pad(np.asarray(y, np.float32).ravel(), (0, pad)).reshape(rows, ROW)
    # a scalar borderValue would fill channel 0 only
    out = cv2.remap(image, mx, my, interpolation, borderMode=border, borderValue=(border_value,) * 4)
    return out.reshape((rows * ROW,) + image.shape[2:])[:n]
