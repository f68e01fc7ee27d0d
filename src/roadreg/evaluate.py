"""Accuracy of a registered pose against ground truth: pose errors, and the seed paper's cone-distance metric.

Cone pairs (Table II of the seed paper): each cone's pixel is located in the cloud at
the estimated pose (roadreg.locate) and the ground distance between every pair is
compared with the true one, in percent.
"""
from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path

import numpy as np

from roadreg.camera import Camera
from roadreg.errors import InputError
from roadreg.io import read_camera, read_cloud, read_pose
from roadreg.locate import locate
from roadreg.pose import Pose
from roadreg.render import Renderer


def pose_errors(estimate: Pose, truth: Pose, up_world: np.ndarray = (0.0, 0.0, 1.0)) -> dict:
    """Rotation error (deg), camera-centre error (m), per world axis (m) and in yaw / pitch / roll (deg)."""
    d_centre = estimate.centre_world - truth.centre_world
    h_est, h_true = estimate.heading(up_world), truth.heading(up_world)
    d_heading = [((a - b + 180.0) % 360.0) - 180.0 for a, b in zip(h_est, h_true)]
    return {
        "rotation_deg": estimate.rotation_error_deg(truth),
        "centre_m": float(np.linalg.norm(d_centre)),
        "centre_xyz_m": [float(v) for v in d_centre],
        "yaw_pitch_roll_deg": [float(v) for v in d_heading],
    }


def cone_distance_errors(renderer: Renderer, camera: Camera, pose: Pose, cones_world: np.ndarray,
                         cones_px: np.ndarray, up_world: np.ndarray = (0.0, 0.0, 1.0)) -> dict:
    """Ground-distance errors (%) between all cone pairs, the cones located at their pixels with `pose`.

    cones_world: (N, 3) true base points; cones_px: (N, 2) their pixels in the photo."""
    up = np.asarray(up_world, np.float64) / np.linalg.norm(up_world)
    located = locate(renderer, camera, pose, cones_px, up)
    found = [loc.xyz_world for loc in located]

    def ground(a: np.ndarray, b: np.ndarray) -> float:
        d = a - b
        return float(np.linalg.norm(d - (d @ up) * up))

    errors = []
    for i, j in combinations(range(len(found)), 2):
        if found[i] is None or found[j] is None:
            continue
        true = ground(cones_world[i], cones_world[j])
        if true > 0.5:  # pairs closer than this make percentages meaningless
            errors.append(100.0 * abs(ground(found[i], found[j]) - true) / true)
    e = np.asarray(errors)
    return {
        "pairs": int(e.size),
        "cones_located": int(sum(f is not None for f in found)),
        "max_pct": float(e.max()) if e.size else None,
        "median_pct": float(np.median(e)) if e.size else None,
        "rmse_pct": float(np.sqrt(np.mean(e ** 2))) if e.size else None,
    }


def evaluate_files(result: str | Path, gt: str | Path, scene_dir: str | Path | None = None,
                   device: str | None = None) -> dict:
    """Errors of result.json against gt.json; with a synthetic scene folder, also the cone-pair distances."""
    pose = read_pose(result)  # a failed result.json holds no pose: a clear error
    out = pose_errors(pose, read_pose(gt))
    if scene_dir is not None:
        scene = Path(scene_dir)
        meta_path = scene / "scene.json"
        try:
            cones = json.loads(meta_path.read_text())["cones"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError):
            raise InputError("expected a synthetic scene's scene.json with 'cones'", meta_path) from None
        if len(cones) >= 2:
            renderer = Renderer(read_cloud(scene / "cloud.laz"), device=device)
            out["cones"] = cone_distance_errors(renderer, read_camera(scene / "camera.json"), pose,
                                                np.array([c["world"] for c in cones], np.float64),
                                                np.array([c["pixel"] for c in cones], np.float64))
    return out
