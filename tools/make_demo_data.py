"""Write the small scene `roadreg demo` ships in data/ (deterministic; rerun to regenerate).

A 60 x 40 m street corner in UTM-sized coordinates: asphalt with lane markings and a
crosswalk, a kerb and sidewalk, a building facade with windows, two poles. Points
carry RGB and intensity (paint brighter than asphalt), as a survey drone would give.

    python tools/make_demo_data.py
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.io import write_camera, write_cloud, write_pose
from roadreg.pose import Pose

ORIGIN = np.array([692500.0, 5339100.0, 410.0])
DATA = Path(__file__).resolve().parents[1] / "data"


def surface(rng, n, u_range, v_range, to_world):
    u = rng.uniform(*u_range, n)
    v = rng.uniform(*v_range, n)
    return u, v, to_world(u, v)


def main() -> None:
    rng = np.random.default_rng(2024)
    parts = []
    # Road: x along the street, y across; lane lines at y = 0 (dashed) and kerbs at y = +-5.
    u, v, xyz = surface(rng, 220_000, (-30, 30), (-5, 5), lambda u, v: np.stack([u, v, np.zeros_like(u)], 1))
    paint = ((np.abs(v) < 0.08) & (np.mod(u, 6.0) < 3.0)) | (np.abs(np.abs(v) - 4.8) < 0.08)
    crosswalk = (np.abs(u - 12.0) < 2.0) & (np.mod(v, 1.0) < 0.5)
    paint |= crosswalk
    gray = np.where(paint, 225, 70 + rng.integers(-8, 8, u.size))
    parts.append((xyz, gray, np.where(paint, 40000, 9000)))
    # Sidewalk (raised 15 cm) with a tile grid, y in [5, 9].
    u, v, xyz = surface(rng, 60_000, (-30, 30), (5, 9), lambda u, v: np.stack([u, v, np.full_like(u, 0.15)], 1))
    joints = (np.mod(u, 0.6) < 0.04) | (np.mod(v - 5, 0.6) < 0.04)
    parts.append((xyz, np.where(joints, 110, 165), np.full(u.size, 15000)))
    # Facade at y = 9, 12 m high, with a window grid.
    u, v, xyz = surface(rng, 90_000, (-30, 30), (0.15, 12), lambda u, v: np.stack([u, np.full_like(u, 9.0), v], 1))
    window = (np.mod(u, 3.0) > 0.8) & (np.mod(u, 3.0) < 2.2) & (np.mod(v, 3.0) > 1.0) & (np.mod(v, 3.0) < 2.4)
    parts.append((xyz, np.where(window, 45, 190), np.where(window, 5000, 20000)))
    # Two poles (0.15 m radius, 7 m high) on the far kerb.
    for px in (-8.0, 18.0):
        a = rng.uniform(0, 2 * np.pi, 4000)
        h = rng.uniform(0, 7, 4000)
        xyz = np.stack([px + 0.15 * np.cos(a), -5.4 + 0.15 * np.sin(a), h], 1)
        parts.append((xyz, np.full(a.size, 150), np.full(a.size, 30000)))
    xyz = np.concatenate([p[0] for p in parts]) + ORIGIN
    xyz[:, 2] += rng.normal(0, 0.01, len(xyz))  # 1 cm range noise
    gray = np.clip(np.concatenate([p[1] for p in parts]), 0, 255).astype(np.uint8)
    intensity = np.concatenate([p[2] for p in parts]).astype(np.float32)
    cloud = PointCloud.from_world(xyz, rgb=np.repeat(gray[:, None], 3, 1), intensity=intensity)
    write_cloud(DATA / "demo_cloud.laz", cloud)
    camera = Camera(960, 540, [[700.0, 0, 479.5], [0, 700.0, 269.5], [0, 0, 1]], [-0.08, 0.01, 0.0, 0.0, 0.0])
    write_camera(DATA / "demo_camera.json", camera)
    # A pole-mounted camera on the near kerb, 6 m up, looking along the street and 18 deg down.
    pose = Pose.from_heading(ORIGIN + [-14.0, -6.5, 6.0], 20.0, 18.0, 0.3)
    write_pose(DATA / "demo_pose.json", pose)
    print(f"wrote {len(cloud)} points, camera {camera.size}, pose at {pose.centre_world.round(2).tolist()}")


if __name__ == "__main__":
    main()
