"""Deterministic value noise for procedural textures (no state: a function of position and seed)."""
from __future__ import annotations

import numpy as np

_M1, _M2, _M3 = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


def _hash01(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int) -> np.ndarray:
    """Uniform [0, 1) per integer lattice point (splitmix64 of the packed coordinates)."""
    with np.errstate(over="ignore"):
        h = (ix.astype(np.uint64) * _M1) ^ (iy.astype(np.uint64) * _M2) ^ (iz.astype(np.uint64) * _M3)
        h ^= np.uint64(seed) * _M1
        h ^= h >> np.uint64(30)
        h *= _M2
        h ^= h >> np.uint64(27)
        h *= _M3
        h ^= h >> np.uint64(31)
    return (h >> np.uint64(40)).astype(np.float64) / float(1 << 24)


def value_noise(p: np.ndarray, cell: float, seed: int) -> np.ndarray:
    """Smooth noise in [-1, 1] at points p (N, 2) or (N, 3), features about `cell` metres wide."""
    p = np.asarray(p, dtype=np.float64) / cell
    if p.shape[1] == 2:
        p = np.concatenate([p, np.zeros((p.shape[0], 1))], axis=1)
    base = np.floor(p)
    f = p - base
    w = f * f * (3.0 - 2.0 * f)
    i = base.astype(np.int64)
    out = np.zeros(p.shape[0])
    for dx in (0, 1):
        wx = w[:, 0] if dx else 1.0 - w[:, 0]
        for dy in (0, 1):
            wy = w[:, 1] if dy else 1.0 - w[:, 1]
            for dz in (0, 1):
                wz = w[:, 2] if dz else 1.0 - w[:, 2]
                out += wx * wy * wz * _hash01(i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz, seed)
    return 2.0 * out - 1.0


def fbm(p: np.ndarray, cell: float, seed: int, octaves: int = 3) -> np.ndarray:
    """Fractal sum of value noise, roughly in [-1, 1]; each octave half the size and amplitude."""
    total = np.zeros(np.asarray(p).shape[0])
    amplitude, norm = 1.0, 0.0
    for k in range(octaves):
        total += amplitude * value_noise(p, cell / 2**k, seed + 7919 * k)
        norm += amplitude
        amplitude *= 0.5
    return total / norm


def noise_field(rng: np.random.Generator, shape: tuple[int, int], cell_px: float) -> np.ndarray:
    """(H, W) float32 smooth noise in about [-1, 1] with features `cell_px` pixels wide (for rasters)."""
    import cv2

    h, w = shape
    gh, gw = max(2, int(np.ceil(h / cell_px)) + 2), max(2, int(np.ceil(w / cell_px)) + 2)
    grid = rng.uniform(-1.0, 1.0, (gh, gw)).astype(np.float32)
    big = cv2.resize(grid, (int((gw - 1) * cell_px), int((gh - 1) * cell_px)), interpolation=cv2.INTER_CUBIC)
    return np.clip(big[:h, :w], -1.0, 1.0)
