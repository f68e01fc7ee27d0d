"""The world's up direction from the ground around the camera (a RANSAC plane fit)."""
from __future__ import annotations

import numpy as np

from roadreg.cloud import PointCloud
from roadreg.errors import InputError


def detect_up(cloud: PointCloud, position_world: np.ndarray, radius: float = 30.0, iterations: int = 300,
              tolerance: float = 0.05, seed: int = 0) -> np.ndarray:
    """(3,) unit normal of the dominant plane within `radius` of the position, pointing towards it.

    The camera hangs above the ground, so the side of the plane it is on is up.
    """
    local = cloud.to_local(np.asarray(position_world, np.float64)[None])[0]
    xyz = cloud.xyz_local.astype(np.float64)
    near = xyz[np.linalg.norm(xyz - local, axis=1) < radius]
    if near.shape[0] < 100:
        raise InputError(f"only {near.shape[0]} points within {radius} m of the position: cannot find the ground")
    rng = np.random.default_rng(seed)
    sample = near[rng.choice(near.shape[0], min(near.shape[0], 50_000), replace=False)]
    best_n, best_a, best_count = np.array([0.0, 0.0, 1.0]), sample[0], -1
    for _ in range(iterations):
        a, b, c = sample[rng.choice(sample.shape[0], 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-9:
            continue
        n /= np.linalg.norm(n)
        count = int((np.abs((sample - a) @ n) < tolerance).sum())
        if count > best_count:
            best_n, best_count, best_a = n, count, a
    inl = sample[np.abs((sample - best_a) @ best_n) < tolerance]
    centred = inl - inl.mean(axis=0)
    n = np.linalg.eigh(centred.T @ centred)[1][:, 0]  # least-squares refit on the inliers
    if np.dot(local - inl.mean(axis=0), n) < 0:
        n = -n
    return n
