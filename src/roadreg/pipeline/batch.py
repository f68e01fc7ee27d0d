"""`roadreg batch`: many cameras against one cloud, read once; resumable.

Manifest (JSON; relative paths are relative to the manifest):

    {"cloud": "survey.laz",
     "cameras": [{"name": "cam01", "image": "cam01.jpg", "camera": "cam01.json",
                  "position": [x, y, z]}, ...]}

A camera may give "init_pose" (a pose file) instead of, or besides, "position".
Each camera's outputs go to OUT/<name>/; result.json is written last, so a camera
whose result.json exists for the same inputs is done and is skipped on a rerun.
OUT/summary.csv lists every camera.
"""
from __future__ import annotations

import csv
import io
import json
import logging
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from roadreg.errors import InputError
from roadreg.io import read_camera, read_cloud, read_pose
from roadreg.io.atomic import check_writable_dir, write_text
from roadreg.io.common import read_json
from roadreg.pipeline.files import load_photo, register_loaded
from roadreg.pipeline.register import RegisterOptions
from roadreg.render import Renderer

log = logging.getLogger(__name__)
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")


@dataclass(frozen=True)
class CameraJob:
    name: str
    image: Path
    camera: Path
    position: np.ndarray | None
    init_pose: Path | None

    def inputs(self) -> dict:
        return {"image": str(self.image), "camera": str(self.camera),
                "position": None if self.position is None else [float(v) for v in self.position],
                "init_pose": None if self.init_pose is None else str(self.init_pose)}


@dataclass(frozen=True)
class Manifest:
    cloud: Path
    jobs: list[CameraJob]


def read_manifest(path: str | Path) -> Manifest:
    """Parse and check a batch manifest; every problem names the manifest and the camera."""
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict) or "cloud" not in data or not isinstance(data.get("cameras"), list) or not data["cameras"]:
        raise InputError('expected {"cloud": ..., "cameras": [...]} with at least one camera', path)
    root = path.parent
    jobs, names = [], set()
    for k, cam in enumerate(data["cameras"]):
        where = f"camera {k + 1}"
        if not isinstance(cam, dict):
            raise InputError(f"{where}: expected an object", path)
        name = str(cam.get("name", ""))
        if not NAME.match(name) or name in names:
            raise InputError(f"{where}: 'name' must be a unique folder name (letters, digits, . _ -), got {name!r}", path)
        names.add(name)
        for key in ("image", "camera"):
            if not isinstance(cam.get(key), str):
                raise InputError(f"camera {name!r}: missing {key!r} (a path)", path)
        position = cam.get("position")
        if position is not None:
            try:
                position = np.array([float(v) for v in position], np.float64)
            except (TypeError, ValueError):
                position = np.zeros(0)
            if position.shape != (3,) or not np.all(np.isfinite(position)):
                raise InputError(f"camera {name!r}: 'position' must be [x, y, z]", path)
        init_pose = cam.get("init_pose")
        if position is None and init_pose is None:
            raise InputError(f"camera {name!r}: give 'position' or 'init_pose'", path)
        jobs.append(CameraJob(name, root / cam["image"], root / cam["camera"], position,
                              None if init_pose is None else root / str(init_pose)))
    return Manifest(root / str(data["cloud"]), jobs)


def _done(out: Path, job: CameraJob) -> dict | None:
    """The finished result of `job` in out, if there is one for the same inputs."""
    path = out / job.name / "result.json"
    try:
        result = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    inputs = {k: v for k, v in result.get("inputs", {}).items() if k != "cloud"}
    return result if inputs == job.inputs() else None


def run_batch(manifest_path: str | Path, out_dir: str | Path, options: RegisterOptions | None = None,
              device: str | None = None, force: bool = False,
              on_camera: Callable[[str, str], None] | None = None) -> list[dict]:
    """Register every camera of the manifest; returns one summary row per camera (also in summary.csv).

    Bad files of one camera fail that camera (status "bad input") and the batch goes on."""
    opts = options or RegisterOptions()
    if opts.do_refine:
        opts.refine.load_models()
    out = Path(out_dir)
    check_writable_dir(out)
    manifest = read_manifest(manifest_path)
    done = {} if force else {j.name: r for j in manifest.jobs if (r := _done(out, j)) is not None}
    todo = [j for j in manifest.jobs if j.name not in done]
    renderer = None
    if todo:
        t0 = time.perf_counter()
        renderer = Renderer(_read_cloud_for(manifest, todo, opts.crop_radius_m), device=device)
        log.info("batch: %d of %d cameras to register, cloud of %d points read in %.1f s", len(todo), len(manifest.jobs),
                 len(renderer.cloud), time.perf_counter() - t0)
    rows = []
    for job in manifest.jobs:
        result = done.get(job.name)
        status = "done earlier" if result is not None else None
        if result is None:
            try:
                camera = read_camera(job.camera)
                photo = load_photo(job.image, camera)
                start = read_pose(job.init_pose) if job.init_pose is not None else None
                inputs = {"cloud": str(manifest.cloud), **job.inputs()}
                result = register_loaded(renderer, camera, photo, job.position, out / job.name, opts, inputs, start).result
                status = "registered" if result["success"] else "not registered"
            except InputError as exc:
                status, result = "bad input", {"success": False, "reason": str(exc)}
        rows.append(_row(job.name, status, result))
        if on_camera is not None:
            on_camera(job.name, status)
    _write_summary(out / "summary.csv", rows)
    return rows


def _read_cloud_for(manifest: Manifest, jobs: list[CameraJob], crop_radius: float | None):
    """The cloud once, cropped to a sphere holding every camera's crop sphere (or whole)."""
    centres = []
    for job in jobs:
        centres.append(job.position if job.position is not None else read_pose(job.init_pose).centre_world)
    if crop_radius is None:
        return read_cloud(manifest.cloud)
    c = np.asarray(centres)
    mid = (c.min(axis=0) + c.max(axis=0)) / 2
    return read_cloud(manifest.cloud, crop_centre_world=tuple(mid),
                      crop_radius=float(np.linalg.norm(c - mid, axis=1).max()) + crop_radius)


def _row(name: str, status: str, result: dict) -> dict:
    q = result.get("quality") or {}
    centre = result.get("camera_centre")
    return {"name": name, "status": status, "success": bool(result.get("success")), "reason": result.get("reason") or "",
            "stage": q.get("stage", ""), "similarity": q.get("similarity", ""),
            "similarity_margin": q.get("similarity_margin", ""), "ground_gap": q.get("ground_gap", ""),
            "centre_x": "" if centre is None else centre[0], "centre_y": "" if centre is None else centre[1],
            "centre_z": "" if centre is None else centre[2],
            "total_s": (result.get("timings_s") or {}).get("total", "")}


def _write_summary(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, buf.getvalue())
