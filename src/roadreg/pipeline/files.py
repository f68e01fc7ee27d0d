"""`roadreg register` on files: read and check the inputs, register, write result.json and the images."""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.errors import InputError
from roadreg.io import read_camera, read_cloud, read_image, read_pose
from roadreg.io.atomic import check_writable_dir
from roadreg.pipeline.outputs import result_dict, write_images, write_result
from roadreg.pipeline.register import RegisterOptions, Registration, register
from roadreg.pose import Pose
from roadreg.render import Renderer

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RegisterRun:
    registration: Registration
    result: dict  # what result.json holds
    paths: list[Path]  # files written


def parse_position(text: str) -> np.ndarray:
    """'X,Y,Z' (world frame, m) -> (3,) float64."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not np.all(np.isfinite(values)):
        raise InputError(f"a position is three numbers X,Y,Z in the cloud's frame, got {text!r}")
    return np.array(values, np.float64)


def load_photo(image_path: str | Path, camera: Camera) -> np.ndarray:
    """The image as stored, checked against the camera's size."""
    photo = read_image(image_path)
    camera.check_image(photo.shape, image_path)
    return photo


def register_loaded(renderer: Renderer, camera: Camera, photo: np.ndarray, position: np.ndarray | None, out_dir: Path,
                    options: RegisterOptions, inputs: dict, init_pose: Pose | None = None,
                    load_s: float = 0.0) -> RegisterRun:
    """Register a loaded photo and write out_dir/result.json, overlay.png and compare.png (atomically)."""
    t0 = time.perf_counter()
    reg = register(renderer, camera, photo, position, options, init_pose)
    paths = write_images(out_dir, renderer, camera, photo, reg)
    timings = {"load": load_s, **{k: v for k, v in reg.timings_s.items() if k != "register"},
               "total": load_s + time.perf_counter() - t0}
    result = result_dict(reg, inputs, timings)
    write_result(out_dir / "result.json", result)
    return RegisterRun(reg, result, [out_dir / "result.json", *paths])


def register_files(image: str | Path, cloud: str | Path, camera: str | Path, position: np.ndarray | None,
                   out_dir: str | Path, options: RegisterOptions | None = None, device: str | None = None,
                   init_pose: str | Path | None = None) -> RegisterRun:
    """Files in, out_dir/result.json + overlay.png + compare.png out. Bad input raises InputError before
    anything is written; a failed registration still writes result.json saying why."""
    opts = options or RegisterOptions()
    t0 = time.perf_counter()
    check_writable_dir(out_dir)
    if opts.do_refine:
        opts.refine.load_models()
    cam = read_camera(camera)
    photo = load_photo(image, cam)
    start = read_pose(init_pose) if init_pose is not None else None
    if position is None and start is None:
        raise InputError("register needs --position X,Y,Z (or --init-pose)")
    centre = position if position is not None else start.centre_world
    crop = opts.crop_radius_m
    cloud_data: PointCloud = read_cloud(cloud, crop_centre_world=None if crop is None else tuple(centre), crop_radius=crop)
    renderer = Renderer(cloud_data, device=device)
    load_s = time.perf_counter() - t0
    log.info("loaded %d points, %dx%d image in %.1f s", len(cloud_data), cam.width, cam.height, load_s)
    inputs = {"image": str(image), "cloud": str(cloud), "camera": str(camera),
              "position": None if position is None else [float(v) for v in position],
              "init_pose": None if init_pose is None else str(init_pose)}
    return register_loaded(renderer, cam, photo, position, Path(out_dir), opts, inputs, start, load_s)
