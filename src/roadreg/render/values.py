"""What each point contributes to a rendered pixel: gray from RGB, normalised intensity, or nothing."""
from __future__ import annotations

import numpy as np

from roadreg.cloud import PointCloud
from roadreg.errors import InputError

APPEARANCES = ("auto", "rgb", "intensity", "headlight", "sky", "depth")


def gray_from_rgb(rgb: np.ndarray) -> np.ndarray:
    """(N,) float32 in [0, 1], ITU-R BT.601 luma (as OpenCV's BGR2GRAY)."""
    rgb = np.asarray(rgb, dtype=np.float32)
    return (rgb @ np.array([0.299, 0.587, 0.114], dtype=np.float32)) / 255.0


def normalised_intensity(intensity: np.ndarray, low_pct: float = 1.0, high_pct: float = 99.0) -> np.ndarray:
    """(N,) float32 in [0, 1]: clipped between robust percentiles, then a square root, which
    compresses the few very bright returns (retro-reflective signs, plates) the way
    photos saturate them."""
    v = np.asarray(intensity, dtype=np.float32)
    lo, hi = np.percentile(v, [low_pct, high_pct]) if v.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    return np.sqrt(np.clip((v - lo) / (hi - lo), 0.0, 1.0)).astype(np.float32)


def resolve_appearance(cloud: PointCloud, appearance: str) -> str:
    """'auto' -> rgb if the cloud has colour, else intensity, else headlight shading."""
    if appearance not in APPEARANCES:
        raise InputError(f"unknown appearance {appearance!r}; expected one of {', '.join(APPEARANCES)}")
    if appearance == "auto":
        if cloud.rgb is not None:
            return "rgb"
        return "intensity" if cloud.intensity is not None else "headlight"
    return appearance


def point_values(cloud: PointCloud, appearance: str) -> np.ndarray:
    """(N,) float32 per-point values for an appearance (zeros for the geometric shadings)."""
    if appearance == "rgb":
        if cloud.rgb is None:
            raise InputError(f"{cloud.source or 'cloud'} has no RGB to render")
        return gray_from_rgb(cloud.rgb)
    if appearance == "intensity":
        if cloud.intensity is None:
            raise InputError(f"{cloud.source or 'cloud'} has no intensity to render")
        return normalised_intensity(cloud.intensity)
    return np.zeros(len(cloud), dtype=np.float32)
