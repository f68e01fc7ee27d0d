"""The real cases of ../shared/realdata for the benchmarks: each case's renderer (one cloud held at a time),
camera, gray photo and ground-truth pose."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from roadreg.camera import Camera
from roadreg.io import read_cloud, read_image
from roadreg.io.images import to_gray_float
from roadreg.pose import Pose
from roadreg.render import Renderer

REALDATA = Path(__file__).resolve().parents[2] / "shared" / "realdata"


@dataclass
class RealCase:
    case: dict  # the cases.json entry (id, source, rough_positions, ...)
    renderer: Renderer
    camera: Camera
    photo: np.ndarray  # (H, W) float32 gray in [0, 1]
    truth: Pose  # T_cam_from_world


def real_cases(realdata: Path = REALDATA, sources: str = "", device: str = "auto") -> Iterator[RealCase]:
    """The cases (of the comma-separated sources, or all), in cases.json order; a cloud is read once per run of
    cases sharing it."""
    wanted = set(sources.split(",")) if sources else None
    renderer, cloud_name = None, None
    for case in json.loads((realdata / "cases.json").read_text())["cases"]:
        if wanted and case["source"] not in wanted:
            continue
        if case["cloud"] != cloud_name:
            renderer, cloud_name = None, case["cloud"]  # free the previous cloud first
            renderer = Renderer(read_cloud(realdata / case["cloud"]), device=device)
        camera = Camera(case["width"], case["height"], np.array(case["K"]), np.array(case["dist"]))
        photo = to_gray_float(read_image(realdata / case["image"]))
        yield RealCase(case, renderer, camera, photo, Pose(np.array(case["T_cam_from_world"])))
