"""Image similarity between a rendered view and a photo, robust to the modality gap."""
from __future__ import annotations

import cv2
import numpy as np


def _gradients(image: np.ndarray, blur_px: float) -> tuple[np.ndarray, np.ndarray]:
    g = cv2.GaussianBlur(np.asarray(image, dtype=np.float32), (0, 0), blur_px)
    return cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1)


def gradient_correlation(render: np.ndarray, photo: np.ndarray, valid: np.ndarray, blur_px: float = 1.0) -> float:
    """sum |g_r . g_p| / sqrt(sum |g_r|^2 sum |g_p|^2) over valid pixels (eroded by 2 px).

    Absolute dot products ignore contrast polarity, which differs between LiDAR
    shading and photos; the value is in [0, 1] and peaks where edges align.
    render, photo: (H, W) float gray; valid: (H, W) bool mask of rendered pixels.
    """
    if render.shape != photo.shape or valid.shape != render.shape:
        raise ValueError(f"shapes differ: render {render.shape}, photo {photo.shape}, valid {valid.shape}")
    rx, ry = _gradients(render, blur_px)
    px, py = _gradients(photo, blur_px)
    mask = cv2.erode(valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    if not mask.any():
        return 0.0
    num = float(np.abs(rx * px + ry * py)[mask].sum())
    den = float(np.sqrt((rx * rx + ry * ry)[mask].sum() * (px * px + py * py)[mask].sum()))
    return num / den if den > 0 else 0.0


def local_normalise(image: np.ndarray, window_px: float, min_sd: float = 0.01) -> np.ndarray:
    """(image - local mean) / local standard deviation over a Gaussian window of `window_px`;
    the deviation is floored at min_sd so that flat regions are not stretched into noise."""
    image = np.asarray(image, np.float32)
    mu = cv2.GaussianBlur(image, (0, 0), window_px)
    var = cv2.GaussianBlur(image * image, (0, 0), window_px) - mu * mu
    return (image - mu) / np.sqrt(np.maximum(var, min_sd * min_sd))


def normalised_clipped(gray: np.ndarray, blur_px: float, window_px: float, clip: float = 3.0) -> np.ndarray:
    """Blurred by blur_px, `local_normalise`d over window_px (deviation floored at 0.02) and clipped to +-clip:
    float32, about zero mean and unit contrast, with no edge outweighing the others by much."""
    g = np.asarray(gray, np.float32)
    if blur_px > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_px)
    return np.clip(local_normalise(g, window_px, 0.02), -clip, clip)


def local_ncc(render: np.ndarray, photo: np.ndarray, valid: np.ndarray, blur_px: float = 2.0,
              window_px: float = 8.0) -> float:
    """Correlation of the two images after each is normalised to zero mean, unit variance in a
    Gaussian window of `window_px`: insensitive to the exposure, gain and shading differences
    between a render and a photo. In [-1, 1]; valid pixels only (eroded by 2 px, holes filled
    with the render's median first so that they add no edges).
    """
    return float(local_ncc_shifted(render, photo, valid, [(0, 0)], blur_px, window_px)[0])


def local_ncc_shifted(render: np.ndarray, photo: np.ndarray, valid: np.ndarray, shifts_px: list[tuple[int, int]],
                      blur_px: float = 2.0, window_px: float = 8.0) -> np.ndarray:
    """`local_ncc` with the photo displaced by each (dx, dy) of shifts_px (integer pixels): render pixel (x, y)
    against photo pixel (x + dx, y + dy), over the valid pixels whose partner lies in the photo. (len(shifts),)
    float64; (0, 0) gives local_ncc. Both images are normalised once for all the shifts."""
    if render.shape != photo.shape or valid.shape != render.shape:
        raise ValueError(f"shapes differ: render {render.shape}, photo {photo.shape}, valid {valid.shape}")
    mask = cv2.erode(valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    scores = np.zeros(len(shifts_px))
    if mask.sum() < 16:
        return scores
    filled = np.where(valid, render, np.median(render[valid])).astype(np.float32)
    a_img = local_normalise(cv2.GaussianBlur(filled, (0, 0), blur_px), window_px)
    b_img = local_normalise(cv2.GaussianBlur(np.asarray(photo, np.float32), (0, 0), blur_px), window_px)
    h, w = mask.shape
    for k, (dx, dy) in enumerate(shifts_px):
        (ry, py), (rx, px) = _overlap(h, int(dy)), _overlap(w, int(dx))
        m = mask[ry, rx]
        if m.sum() < 16:
            continue
        a, b = a_img[ry, rx][m], b_img[py, px][m]
        a, b = a - a.mean(), b - b.mean()
        den = float(np.sqrt((a * a).sum() * (b * b).sum()))
        scores[k] = float((a * b).sum()) / den if den > 0 else 0.0
    return scores


def _overlap(n: int, d: int) -> tuple[slice, slice]:
    """The index ranges i (render) and i + d (photo) that both lie in [0, n)."""
    return slice(max(0, -d), n - max(0, d)), slice(max(0, d), n - max(0, -d))
