"""Pose files (JSON with `T_cam_from_world`) and exporters to other tools' conventions."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from roadreg.errors import InputError, PoseError
from roadreg.io.atomic import write_text
from roadreg.io.common import read_json
from roadreg.pose import Pose, quat_wxyz_from_matrix


def read_pose(path: str | Path) -> Pose:
    """Any JSON with a 4x4 `T_cam_from_world` (row-major nested lists)."""
    d = read_json(path, PoseError)
    if not isinstance(d, dict) or "T_cam_from_world" not in d:
        raise PoseError("no 'T_cam_from_world' key: not a pose file", path)
    if d["T_cam_from_world"] is None:
        raise PoseError(f"holds no pose (T_cam_from_world is null; reason: {d.get('reason')})", path)
    try:
        return Pose(np.array(d["T_cam_from_world"], dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise PoseError(f"T_cam_from_world is not a 4x4 matrix of numbers ({exc})", path) from exc
    except PoseError as exc:
        raise PoseError(str(exc), path) from exc


def pose_dict(pose: Pose) -> dict:
    """The pose part of a pose/result file."""
    return {
        "T_cam_from_world": pose.T_cam_from_world.tolist(),
        "T_world_from_cam": pose.T_world_from_cam.tolist(),
        "camera_centre": pose.centre_world.tolist(),
    }


def write_pose(path: str | Path, pose: Pose, **extra) -> None:
    """A pose file (JSON) with the matrices, the camera centre and any extra keys, atomically."""
    write_text(path, json.dumps({**pose_dict(pose), **extra}, indent=2) + "\n")


def to_opencv_yaml(pose: Pose) -> str:
    """OpenCV FileStorage YAML with rvec and tvec (world -> camera, as solvePnP returns)."""
    rvec, tvec = pose.to_rvec_tvec()

    def mat(name: str, v: np.ndarray) -> str:
        data = ", ".join(repr(float(x)) for x in v)
        return f"{name}: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ {data} ]\n"

    return "%YAML:1.0\n---\n" + mat("rvec", rvec) + mat("tvec", tvec)


def to_colmap_line(pose: Pose, image_id: int, camera_id: int, name: str) -> str:
    """A COLMAP images.txt line: IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME (world -> camera)."""
    q = quat_wxyz_from_matrix(pose.R)
    t = pose.t
    nums = " ".join(repr(float(x)) for x in (*q, *t))
    return f"{image_id} {nums} {camera_id} {name}"


def to_dvlc_calib(pose: Pose) -> dict:
    """direct_visual_lidar_calibration calib.json `results`: T_lidar_camera = [x y z qx qy qz qw],
    the camera's pose in the cloud's frame (the inverse of T_cam_from_world)."""
    T = pose.T_world_from_cam
    w, x, y, z = quat_wxyz_from_matrix(T[:3, :3])
    return {"results": {"T_lidar_camera": [*map(float, T[:3, 3]), float(x), float(y), float(z), float(w)]}}


def to_matrix_text(pose: Pose) -> str:
    """T_cam_from_world as four lines of four numbers."""
    return "\n".join(" ".join(f"{v:.17g}" for v in row) for row in pose.T_cam_from_world) + "\n"


EXPORTERS = {
    "opencv-yaml": lambda pose, name: to_opencv_yaml(pose),
    "colmap": lambda pose, name: to_colmap_line(pose, 1, 1, name) + "\n",
    "dvlc": lambda pose, name: json.dumps(to_dvlc_calib(pose), indent=2) + "\n",
    "matrix": lambda pose, name: to_matrix_text(pose),
}


def export_pose(path: str | Path, pose: Pose, fmt: str, image_name: str = "image.png") -> None:
    """Write `pose` in one of EXPORTERS' conventions, atomically."""
    if fmt not in EXPORTERS:
        raise InputError(f"unknown pose format {fmt!r}; expected one of {', '.join(EXPORTERS)}")
    write_text(path, EXPORTERS[fmt](pose, image_name))
