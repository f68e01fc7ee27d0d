"""Shared fixtures: the real cases in ../shared/realdata and Warp devices to test on."""
from __future__ import annotations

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
