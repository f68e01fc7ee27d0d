"""Camera intrinsics files: camera.json, OpenCV FileStorage YAML, ROS camera_info YAML, KITTI calib."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.errors import CameraError, InputError
from roadreg.io.atomic import write_text
from roadreg.io.common import read_json

_ROS_MODELS = {"pinhole": "pinhole", "plumb_bob": "pinhole", "rational_polynomial": "pinhole", "equidistant": "fisheye", "fisheye": "fisheye"}


def read_camera(path: str | Path, image_size: tuple[int, int] | None = None) -> Camera:
    """Read intrinsics by extension: .json (camera.json), .yaml/.yml (OpenCV or ROS), .txt (KITTI calib, P2).

    image_size (width, height) is needed for KITTI calib files, which carry none.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    suffix = path.suffix.lower()
    readers = {".json": _from_json, ".yaml": _from_yaml, ".yml": _from_yaml,
               ".txt": lambda p: read_kitti_calib(p, image_size)}
    try:
        if suffix in readers:
            camera = readers[suffix](path)
            camera.check_invertible()
            return camera
    except CameraError as exc:
        if exc.path is None:
            raise CameraError(str(exc), path) from exc
        raise
    raise CameraError(f"unknown camera file extension {suffix!r}; expected .json, .yaml, .yml or .txt (KITTI)", path)


def _from_json(path: Path) -> Camera:
    d = read_json(path, CameraError)
    missing = [k for k in ("width", "height", "K") if k not in d]
    if missing:
        raise CameraError(f"camera.json lacks {', '.join(missing)}", path)
    size = (d["width"], d["height"])
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and float(v).is_integer() for v in size):
        raise CameraError(f"width and height must be whole numbers of pixels, got {size[0]!r} x {size[1]!r}", path)
    try:
        return Camera(int(size[0]), int(size[1]), np.array(d["K"], dtype=np.float64),
                      np.array(d.get("dist") or [], dtype=np.float64), d.get("model", "pinhole"))
    except (TypeError, ValueError) as exc:
        raise CameraError(f"bad value in camera.json ({exc})", path) from exc


def _node_numbers(node: cv2.FileNode) -> np.ndarray | None:
    """Numbers of an OpenCV matrix node, a ROS {rows, cols, data} map or a plain sequence."""
    if node.empty():
        return None
    if node.isMap():
        if not node.getNode("data").empty() and node.getNode("dt").empty():
            return _node_numbers(node.getNode("data"))
        mat = node.mat()
        return None if mat is None else np.asarray(mat, dtype=np.float64).reshape(-1)
    if node.isSeq():
        return np.array([node.at(i).real() for i in range(node.size())], dtype=np.float64)
    return None


def _first(fs: cv2.FileStorage, *names: str) -> cv2.FileNode:
    for name in names:
        node = fs.getNode(name)
        if not node.empty():
            return node
    return fs.getNode(names[0])


def _from_yaml(path: Path) -> Camera:
    text = path.read_text(errors="replace")
    if not text.lstrip().startswith("%YAML"):
        text = "%YAML:1.0\n---\n" + text  # ROS writes plain YAML; OpenCV's parser needs the directive
    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except cv2.error as exc:
        raise CameraError(f"not a YAML file OpenCV can parse ({str(exc).strip().splitlines()[-1]})", path) from exc
    try:
        K = _node_numbers(_first(fs, "camera_matrix", "K", "k"))
        dist = _node_numbers(_first(fs, "distortion_coefficients", "D", "d"))
        w_node = _first(fs, "image_width", "width")
        h_node = _first(fs, "image_height", "height")
        size = None if w_node.empty() or h_node.empty() else (int(w_node.real()), int(h_node.real()))
        model_node = _first(fs, "distortion_model", "model")
        model_name = model_node.string() if model_node.isString() else "plumb_bob"
    finally:
        fs.release()
    if K is None or K.size != 9:
        raise CameraError("no 3x3 camera_matrix / K in YAML", path)
    if size is None:
        raise CameraError("no image_width/image_height (or width/height) in YAML", path)
    model = _ROS_MODELS.get(model_name.lower())
    if model is None:
        raise CameraError(f"unsupported distortion_model {model_name!r}", path)
    if dist is None or not np.any(dist):
        dist = np.zeros(0)
    return Camera(size[0], size[1], K.reshape(3, 3), dist, model)


def read_kitti_calib(path: str | Path, image_size: tuple[int, int] | None) -> Camera:
    """Intrinsics of KITTI's left colour camera from the `P2:` line of a calib file.

    The rectified images have no distortion. P2's fourth column (the stereo
    baseline term) is an extrinsic and is left to `read_kitti_velo_to_cam2`.
    """
    path = Path(path)
    mats = _kitti_matrices(path)
    if "P2" not in mats or mats["P2"].size != 12:
        raise CameraError("KITTI calib has no 'P2:' line with 12 values", path)
    if image_size is None:
        raise CameraError("KITTI calib files carry no image size: pass the image's width and height", path)
    P2 = mats["P2"].reshape(3, 4)
    return Camera(int(image_size[0]), int(image_size[1]), P2[:, :3], np.zeros(0), "pinhole")


def read_kitti_velo_to_cam2(path: str | Path) -> np.ndarray:
    """T_cam2_from_velo (4x4): P2's baseline shift @ R0_rect @ Tr_velo_to_cam of a KITTI calib file."""
    path = Path(path)
    mats = _kitti_matrices(path)
    for key, size in (("P2", 12), ("R0_rect", 9), ("Tr_velo_to_cam", 12)):
        if key not in mats or mats[key].size != size:
            raise CameraError(f"KITTI calib has no '{key}:' line with {size} values", path)
    P2 = mats["P2"].reshape(3, 4)
    shift = np.eye(4)
    shift[:3, 3] = np.linalg.solve(P2[:, :3], P2[:, 3])
    R0 = np.eye(4)
    R0[:3, :3] = mats["R0_rect"].reshape(3, 3)
    Tr = np.eye(4)
    Tr[:3, :] = mats["Tr_velo_to_cam"].reshape(3, 4)
    return shift @ R0 @ Tr


def _kitti_matrices(path: Path) -> dict[str, np.ndarray]:
    out = {}
    for line in path.read_text(errors="replace").splitlines():
        if ":" not in line:
            continue
        key, values = line.split(":", 1)
        try:
            out[key.strip()] = np.array([float(v) for v in values.split()], dtype=np.float64)
        except ValueError as exc:
            raise CameraError(f"bad number on KITTI calib line {key.strip()!r} ({exc})", path) from exc
    return out


def write_camera(path: str | Path, camera: Camera) -> None:
    """camera.json, atomically."""
    write_text(path, json.dumps(camera.to_dict(), indent=2) + "\n")
