"""Small synthetic clouds with known geometry for renderer tests."""
from __future__ import annotations

import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.pose import Pose

K_SMALL = np.array([[80.0, 0.0, 47.5], [0.0, 80.0, 35.5], [0.0, 0.0, 1.0]])


def small_camera(dist=()) -> Camera:
    return Camera(96, 72, K_SMALL, np.asarray(dist, dtype=np.float64))


def checker(u: np.ndarray, v: np.ndarray, cell: float) -> np.ndarray:
    return ((np.floor(u / cell) + np.floor(v / cell)) % 2).astype(np.float64)


def plane_cloud(rng, distance: float, half: float, spacing: float, origin=(500000.0, 4000000.0, 100.0),
                cell: float = 0.5) -> PointCloud:
    """A checkered plane z_cam = distance seen by `facing_pose(origin)`: jittered grid, RGB texture."""
    g = np.arange(-half, half, spacing)
    x, y = np.meshgrid(g, g)
    x = x.ravel() + rng.uniform(-0.3, 0.3, x.size) * spacing
    y = y.ravel() + rng.uniform(-0.3, 0.3, y.size) * spacing
    # World frame: the plane is vertical at world x = origin_x + distance, camera looks along +x.
    xyz = np.stack([np.full(x.size, distance), -x, -y], 1) + np.asarray(origin)
    val = (40 + 170 * checker(x, y, cell)).astype(np.uint8)
    return PointCloud.from_world(xyz, rgb=np.repeat(val[:, None], 3, 1))


def facing_pose(origin=(500000.0, 4000000.0, 100.0)) -> Pose:
    """Camera at `origin` looking along world +x, upright (world z up)."""
    return Pose.from_heading(np.asarray(origin, dtype=np.float64), 0.0, 0.0, 0.0)
