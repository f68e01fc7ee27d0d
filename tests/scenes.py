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


BOX_MIN = np.array([8.0, -0.5, 0.0])  # metres from the origin: a 1 x 1 x 1.2 m box on level ground
BOX_MAX = np.array([9.0, 0.5, 1.2])


def box_on_ground_cloud(rng, origin=(500000.0, 4000000.0, 100.0)) -> PointCloud:
    """A box (BOX_MIN..BOX_MAX from `origin`; its front face and top, 1.5 cm spacing) standing on ground that
    spans 2-20 m along world +x (4 cm spacing), one intensity everywhere: only its geometry has edges."""
    def jittered(a0, a1, b0, b1, spacing):
        a, b = np.meshgrid(np.arange(a0, a1, spacing), np.arange(b0, b1, spacing))
        jitter = rng.uniform(-0.3, 0.3, (2, a.size)) * spacing
        return a.ravel() + jitter[0], b.ravel() + jitter[1]

    gx, gy = jittered(2.0, 20.0, -8.0, 8.0, 0.04)
    ground = np.stack([gx, gy, np.zeros_like(gx)], 1)
    ground = ground[~np.all((ground >= BOX_MIN - 0.01) & (ground <= BOX_MAX + 0.01), axis=1)]
    fy, fz = jittered(BOX_MIN[1], BOX_MAX[1], BOX_MIN[2], BOX_MAX[2], 0.015)
    front = np.stack([np.full_like(fy, BOX_MIN[0]), fy, fz], 1)
    tx, ty = jittered(BOX_MIN[0], BOX_MAX[0], BOX_MIN[1], BOX_MAX[1], 0.015)
    top = np.stack([tx, ty, np.full_like(tx, BOX_MAX[2])], 1)
    xyz = np.concatenate([ground, front, top]) + np.asarray(origin)
    return PointCloud.from_world(xyz, intensity=np.full(len(xyz), 0.5, np.float32))


def distance_to_box_outline(xyz: np.ndarray) -> np.ndarray:
    """(N,) distance (m) of points (N, 3), relative to the origin, to the nearest edge of the box's front face
    and top, the edges a camera in front of it and above it can see."""
    (x0, y0, z0), (x1, y1, z1) = BOX_MIN, BOX_MAX
    segments = [((x0, y0, z1), (x0, y1, z1)), ((x1, y0, z1), (x1, y1, z1)), ((x0, y0, z1), (x1, y0, z1)),
                ((x0, y1, z1), (x1, y1, z1)), ((x0, y0, z0), (x0, y1, z0)), ((x0, y0, z0), (x0, y0, z1)),
                ((x0, y1, z0), (x0, y1, z1))]
    out = np.full(len(xyz), np.inf)
    for a, b in segments:
        a, b = np.asarray(a), np.asarray(b)
        t = np.clip((xyz - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        out = np.minimum(out, np.linalg.norm(xyz - (a + t[:, None] * (b - a)), axis=1))
    return out


TILE_M = 0.6  # the tiles' pitch in ground_texture_scene


def ground_texture_scene(texture: str, origin=(500000.0, 4000000.0, 100.0)) -> tuple[PointCloud, Camera, Pose]:
    """Level ground (x 0-30 m, y -12-12 m from `origin`, 4 cm grid) with an intensity texture, and a 320x240
    camera 5 m above the origin pitched 45 deg down, looking along +x. texture "tiles": dark 4 cm joints every
    TILE_M along x and y, nothing else (a view that fits equally a tile apart); "noise": value noise 15 cm wide."""
    from roadreg.synth.noise import value_noise

    g = np.arange(0.0, 30.0, 0.04)
    x, y = np.meshgrid(g, g - 12.0)
    x, y = x.ravel(), y.ravel()
    if texture == "tiles":
        joint = (np.mod(x, TILE_M) < 0.04) | (np.mod(y, TILE_M) < 0.04)
        value = np.where(joint, 0.2, 0.7)
    else:
        value = 0.5 + 0.4 * value_noise(np.stack([x, y], 1), 0.15, 7)
    xyz = np.stack([x, y, np.zeros_like(x)], 1) + np.asarray(origin)
    cloud = PointCloud.from_world(xyz, intensity=value.astype(np.float32))
    camera = Camera(320, 240, [[480.0, 0, 159.5], [0, 480.0, 119.5], [0, 0, 1]])
    return cloud, camera, Pose.from_heading(np.asarray(origin) + [0.0, 0.0, 5.0], 0.0, 45.0, 0.0)

