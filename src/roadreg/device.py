"""Choosing and initialising the Warp device (auto | cpu | cuda[:N])."""
from __future__ import annotations

import os

from roadreg.errors import DeviceError

DEVICE_ENV = "ROADREG_DEVICE"
DEVICE_CHOICES = ("auto", "cpu", "cuda")


def init_warp():
    """Import and initialise Warp (idempotent), without its start-up banner; returns the module."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    return wp


def default_device_name() -> str:
    """The device named by $ROADREG_DEVICE, else 'auto'."""
    return os.environ.get(DEVICE_ENV, "auto") or "auto"


def resolve_device(name: str | None = None) -> str:
    """A Warp device string for 'auto', 'cpu', 'cuda' or 'cuda:N'.

    'auto' takes the first CUDA device when there is one, else the CPU; asking for
    CUDA where Warp sees none raises DeviceError.
    """
    name = (name or default_device_name()).strip().lower()
    if name not in DEVICE_CHOICES and not (name.startswith("cuda:") and name[5:].isdigit()):
        raise DeviceError(f"unknown device {name!r}; expected auto, cpu, cuda or cuda:N")
    if name == "cpu":
        return "cpu"
    wp = init_warp()
    count = wp.get_cuda_device_count()
    if name == "auto":
        return "cuda:0" if count > 0 else "cpu"
    index = int(name[5:]) if ":" in name else 0
    if count == 0:
        raise DeviceError("CUDA was requested (--device cuda) but Warp finds no CUDA device or driver here; use --device cpu or auto")
    if index >= count:
        raise DeviceError(f"CUDA device {index} was requested but only {count} CUDA device(s) exist")
    return f"cuda:{index}"
