"""Shared fixtures: the real cases in ../shared/realdata, Warp devices to test on, and a geometry-only scene."""
from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

REALDATA = Path(os.environ.get("ROADREG_REALDATA", Path(__file__).resolve().parents[2] / "shared" / "realdata"))


def realdata_cases() -> list[dict]:
    path = REALDATA / "cases.json"
    if not path.is_file():
        return []
    return json.loads(path.read_text())["cases"]


@pytest.fixture(scope="session")
def realdata() -> Path:
    if not (REALDATA / "cases.json").is_file():
        pytest.skip(f"real data not found at {REALDATA} (set ROADREG_REALDATA)")
    return REALDATA


def warp_devices() -> list[str]:
    """Warp's CPU device always, plus the first CUDA device when present."""
    from roadreg.device import init_warp

    wp = init_warp()
    return ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() > 0 else [])


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def shaded_scene():
    """A geometry-only cloud, the 'photo' its own shaded view at the truth (the machinery free of a modality gap),
    and a start 1 deg / 0.19 m off: (scene, renderer, photo, start)."""
    from roadreg.pose import Pose
    from roadreg.render import Renderer
    from roadreg.render.fill import fill_holes
    from roadreg.synth import SynthOptions, generate_scene

    s = generate_scene("intersection", 1, SynthOptions(width=960, height=540, points=600_000, distortion=False))
    renderer = Renderer(dataclasses.replace(s.cloud, rgb=None, intensity=None), device="cpu")
    view = renderer.render(s.camera, s.pose)
    start = s.pose.perturbed(np.r_[0.0, 0.0, 0.0, np.radians(1.0) * np.array([0.6, 0.0, 0.8])])
    T = start.T_world_from_cam.copy()
    T[:3, 3] += [0.15, -0.1, 0.05]
    return s, renderer, fill_holes(view.gray, view.valid), Pose(np.linalg.inv(T))
