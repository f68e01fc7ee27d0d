"""Edge pixels that come out alike on a photo and on a rendered view: Canny with thresholds set
from each image's own gradient statistics (no per-image tuning), optionally LSD line segments or
the ridges of a learned edge network (HED, or an ONNX model given by path)."""
from __future__ import annotations

import cv2
import numpy as np

from roadreg.edges.learned import edge_network, ridge_maxima
from roadreg.similarity import local_normalise

EDGE_METHODS = ("canny", "lsd", "hed", "onnx")
MIN_GRADIENT = 0.25  # Sobel magnitude on the normalised image (a 0.2 step there gives about 0.8)


def normalised(gray: np.ndarray, window_px: float = 16.0) -> np.ndarray:
    """Local contrast normalisation to about [0, 1]: exposure and shading differences removed."""
    # the floor (3 % contrast) keeps flat regions from being stretched into halos of false edges
    return np.clip(0.5 + 0.2 * local_normalise(gray, window_px, min_sd=0.03), 0.0, 1.0)


def line_segments(gray: np.ndarray, min_length_px: float = 0.0) -> np.ndarray:
    """(N, 4) float32 line segments x0 y0 x1 y1 (px) of a float gray image in [0, 1], at least min_length_px long."""
    seg = _segments(normalised(gray))
    return seg[np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]) >= min_length_px]


def _segments(img: np.ndarray) -> np.ndarray:
    lines = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD).detect(np.round(img * 255).astype(np.uint8))[0]
    return np.zeros((0, 4), np.float32) if lines is None else lines.reshape(-1, 4)


def _gradient(img: np.ndarray, sigma_px: float) -> tuple[np.ndarray, np.ndarray]:
    blurred = cv2.GaussianBlur(img, (0, 0), sigma_px)
    return cv2.Sobel(blurred, cv2.CV_32F, 1, 0), cv2.Sobel(blurred, cv2.CV_32F, 0, 1)


def edge_mask(gray: np.ndarray, method: str = "canny", sigma_px: float = 1.5, keep: float = 0.12,
              valid: np.ndarray | None = None, model: str | None = None) -> np.ndarray:
    """(H, W) bool edge pixels of a float gray image in [0, 1] (edges_and_gradient's first output)."""
    return edges_and_gradient(gray, method, sigma_px, keep, valid, model)[0]


def edges_and_gradient(gray: np.ndarray, method: str = "canny", sigma_px: float = 1.5, keep: float = 0.12,
                       valid: np.ndarray | None = None, model: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool edge pixels of a float gray image in [0, 1], and the (H, W, 2) float32 gradient (d/du, d/dv)
    of the normalised image blurred by sigma_px, which points from dark to bright across an edge.

    canny: hysteresis thresholds at the (1 - keep) and (1 - 2.5 keep) quantiles of the
    gradient magnitude (with a floor), so that about the same share of strong edges survives
    on any image and an image with few edges does not get invented ones.
    lsd: OpenCV's line segment detector, segments drawn one pixel wide.
    hed / onnx: the ridge lines of an edge network's probability (roadreg.edges.learned) on the
    normalised image: the shipped HED, or the ONNX model at `model` (required for onnx).
    valid: where the image has content (a render's mask); edges along its border are dropped.
    """
    if method not in EDGE_METHODS:
        raise ValueError(f"unknown edge method {method!r}; expected one of {', '.join(EDGE_METHODS)}")
    if method == "onnx" and model is None:
        raise ValueError("the onnx edge method needs a model path")
    img = normalised(gray)
    gx, gy = _gradient(img, sigma_px)
    gradient = np.stack([gx, gy], -1)
    if method == "lsd":
        mask = np.zeros(img.shape, np.uint8)
        for x0, y0, x1, y1 in _segments(img):
            a, b = np.rint([x0, y0]).astype(int), np.rint([x1, y1]).astype(int)
            cv2.line(mask, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 1, 1)
        out = mask > 0
    elif method in ("hed", "onnx"):
        prob = edge_network(model if method == "onnx" else None).probability(img)
        out = ridge_maxima(prob, gradient, keep, valid)
    else:
        mag = np.hypot(gx, gy)
        sel = mag[valid] if valid is not None else mag
        if sel.size == 0 or not np.any(sel > 0):
            return np.zeros(img.shape, bool), gradient
        # at most `keep` of the pixels, and never edges weaker than a few percent of local contrast
        high = max(float(np.quantile(sel, 1.0 - keep)), MIN_GRADIENT)
        low = max(float(np.quantile(sel, max(0.0, 1.0 - 2.5 * keep))), 0.4 * MIN_GRADIENT)
        scale = 1000.0  # Canny takes int16 gradients: keep three decimals of the float ones
        dx, dy = np.round(gx * scale).astype(np.int16), np.round(gy * scale).astype(np.int16)
        out = cv2.Canny(dx, dy, low * scale, high * scale, L2gradient=True) > 0
    if valid is not None:
        out &= cv2.erode(valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    return out, gradient
