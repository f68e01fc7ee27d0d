"""Shared steps of the readers: JSON files, exact reads, finite checks, cropping."""
from __future__ import annotations

import logging
import json
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from roadreg.cloud import PointCloud, default_origin
from roadreg.errors import FormatError, InputError

log = logging.getLogger(__name__)


def read_json(path: str | Path, error: type[InputError] = InputError):
    """The parsed JSON of a file; a missing file or bad JSON raises `error` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"not valid JSON ({exc})", path) from exc


@dataclass(frozen=True)
class Crop:
    """Keep points within `radius` m (3D distance) of `centre_world` (3,)."""

    centre_world: tuple[float, float, float]
    radius: float

    def __post_init__(self) -> None:
        if not (self.radius > 0 and np.isfinite(self.radius)):
            raise InputError(f"crop radius must be a positive number of metres, got {self.radius}")

    def mask(self, xyz_world: np.ndarray) -> np.ndarray:
        d = np.asarray(xyz_world, dtype=np.float64) - np.asarray(self.centre_world, dtype=np.float64)
        return np.einsum("ij,ij->i", d, d) <= self.radius * self.radius


def _constant(values: np.ndarray | None, path: str | Path, name: str) -> bool:
    """True (and a warning) when every point has the same value: such a field (black RGB written by a tool that had
    no colour, say) would render a flat view, so the cloud is treated as geometry only."""
    if values is None or len(values) < 2 or not np.all(values == values[:1]):
        return False
    log.warning("%s: every point has the same %s %s; rendering from geometry instead", path, name,
                np.asarray(values[0]).tolist())
    return True


def read_exact(f: BinaryIO, n: int, path: str | Path, what: str) -> bytes:
    """Read exactly n bytes or raise FormatError naming the file and the shortfall."""
    data = f.read(n)
    if len(data) != n:
        raise FormatError(f"file is truncated: expected {n} bytes of {what}, found {len(data)}", path)
    return data


def finite_mask(xyz: np.ndarray) -> np.ndarray:
    return np.all(np.isfinite(xyz), axis=1)


def finish_cloud(
    path: str | Path,
    xyz_world: np.ndarray,
    rgb: np.ndarray | None = None,
    intensity: np.ndarray | None = None,
    crop: Crop | None = None,
    n_dropped: int = 0,
    origin: np.ndarray | None = None,
) -> PointCloud:
    """Drop non-finite points (counted), crop, refuse an empty result, build the cloud."""
    xyz = np.asarray(xyz_world, dtype=np.float64).reshape(-1, 3)
    keep = finite_mask(xyz)
    if intensity is not None:
        keep &= np.isfinite(intensity)
    n_dropped += int((~keep).sum())
    if crop is not None:
        keep &= crop.mask(np.where(keep[:, None], xyz, 0.0))
    total = xyz.shape[0]
    xyz = xyz[keep]
    rgb = None if rgb is None else np.asarray(rgb)[keep]
    intensity = None if intensity is None else np.asarray(intensity, dtype=np.float32)[keep]
    if xyz.shape[0] == 0:
        if crop is not None and total > n_dropped:
            raise empty_crop_error(path, crop, total)
        raise InputError(f"cloud has no usable points ({total} read, {n_dropped} non-finite)", path)
    if n_dropped:
        log.warning("%s: dropped %d points with NaN/inf coordinates or intensity", path, n_dropped)
    rgb, intensity = (None if _constant(values, path, name) else values
                      for values, name in ((rgb, "colour"), (intensity, "intensity")))
    if origin is None:
        origin = np.round(np.asarray(crop.centre_world, dtype=np.float64)) if crop is not None else default_origin(xyz)
    cloud = PointCloud.from_world(xyz, rgb, intensity, origin=origin, source=str(path))
    cloud.n_dropped_nonfinite = n_dropped
    return cloud


def empty_crop_error(path: str | Path, crop: Crop, total: int) -> InputError:
    return InputError(f"no points within {crop.radius} m of {list(crop.centre_world)} (the file has {total} points)", path)


def rgb_to_uint8(rgb: np.ndarray, sixteen_bit: bool | None = None) -> np.ndarray:
    """Colour channels (N, 3) of any integer type -> uint8; 16-bit when any value > 255 unless told."""
    rgb = np.asarray(rgb)
    if sixteen_bit is None:
        sixteen_bit = rgb.size > 0 and int(rgb.max()) > 255
    if sixteen_bit:
        return (rgb.astype(np.uint32) >> 8).astype(np.uint8)
    return np.clip(rgb, 0, 255).astype(np.uint8)
