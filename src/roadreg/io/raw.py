"""Headerless vehicle sweeps (KITTI .bin, nuScenes .pcd.bin) and NumPy NPZ clouds."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from roadreg.cloud import PointCloud
from roadreg.errors import FormatError
from roadreg.io.common import Crop, finish_cloud, rgb_to_uint8


def read_float_records(path: str | Path, columns: int, what: str, crop: Crop | None = None) -> PointCloud:
    """float32 records of `columns` values (x, y, z, intensity, ...) with no header."""
    path = Path(path)
    size = path.stat().st_size
    record = 4 * columns
    if size == 0:
        raise FormatError(f"{what} file is empty (0 points)", path)
    if size % record:
        raise FormatError(
            f"{what} file size {size} is not a multiple of {record} bytes ({columns} float32 per point): truncated or not {what}",
            path,
        )
    data = np.fromfile(path, dtype="<f4").reshape(-1, columns)
    return finish_cloud(path, data[:, :3].astype(np.float64), None, data[:, 3].copy(), crop=crop)


def read_kitti_bin(path: str | Path, crop: Crop | None = None) -> PointCloud:
    """KITTI velodyne .bin: float32 x, y, z, reflectance."""
    return read_float_records(path, 4, "KITTI .bin", crop)


def read_nuscenes_bin(path: str | Path, crop: Crop | None = None) -> PointCloud:
    """nuScenes .pcd.bin: float32 x, y, z, intensity, ring."""
    return read_float_records(path, 5, "nuScenes .pcd.bin", crop)


def read_npz(path: str | Path, crop: Crop | None = None) -> PointCloud:
    """NPZ with `xyz` (N, 3) world coordinates, optional `rgb` (N, 3) and `intensity` (N,)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise FormatError(f"not a readable NPZ file ({exc})", path) from exc
    if "xyz" not in arrays:
        raise FormatError(f"NPZ has no 'xyz' array (found {', '.join(sorted(arrays)) or 'none'})", path)
    xyz = np.asarray(arrays["xyz"], dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise FormatError(f"'xyz' must have shape (N, 3), found {xyz.shape}", path)
    n = xyz.shape[0]
    rgb = arrays.get("rgb")
    if rgb is not None:
        if rgb.shape != (n, 3):
            raise FormatError(f"'rgb' must have shape ({n}, 3), found {rgb.shape}", path)
        rgb = rgb_to_uint8(rgb, sixteen_bit=rgb.dtype.itemsize > 1 and rgb.max(initial=0) > 255)
    intensity = arrays.get("intensity")
    if intensity is not None and intensity.shape != (n,):
        raise FormatError(f"'intensity' must have shape ({n},), found {intensity.shape}", path)
    return finish_cloud(path, xyz, rgb, intensity, crop=crop)


def write_npz(path: str | Path, cloud: PointCloud) -> None:
    """NPZ with float64 world `xyz` and, when present, `rgb` and `intensity`."""
    arrays = {"xyz": cloud.xyz_world}
    if cloud.rgb is not None:
        arrays["rgb"] = cloud.rgb
    if cloud.intensity is not None:
        arrays["intensity"] = cloud.intensity
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)
