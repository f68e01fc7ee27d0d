"""Read and write point clouds by file extension."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from roadreg.cloud import PointCloud
from roadreg.errors import InputError, UnsupportedFormatError
from roadreg.io.atomic import atomic_path
from roadreg.io.common import Crop
from roadreg.io.las import read_las, write_las
from roadreg.io.pcd import read_pcd
from roadreg.io.ply import read_ply, write_ply
from roadreg.io.raw import read_kitti_bin, read_npz, read_nuscenes_bin, write_npz

READERS: dict[str, Callable[..., PointCloud]] = {
    ".las": read_las, ".laz": read_las, ".ply": read_ply, ".pcd": read_pcd,
    ".pcd.bin": read_nuscenes_bin, ".bin": read_kitti_bin, ".npz": read_npz,
}
WRITERS: dict[str, Callable[[Path, PointCloud], None]] = {
    ".las": write_las, ".laz": write_las, ".ply": write_ply, ".npz": write_npz,
}


def cloud_suffix(path: str | Path) -> str:
    """The format key of a path: '.pcd.bin' for nuScenes sweeps, else the lower-case suffix."""
    name = Path(path).name.lower()
    return ".pcd.bin" if name.endswith(".pcd.bin") else Path(name).suffix


def read_cloud(
    path: str | Path,
    crop_centre_world: tuple[float, float, float] | None = None,
    crop_radius: float | None = None,
) -> PointCloud:
    """Read any supported cloud; with a centre and radius, keep only points within radius (m).

    LAS/LAZ are read by chunks so that only the kept points are held in memory.
    """
    path = Path(path)
    suffix = cloud_suffix(path)
    if suffix not in READERS:
        raise UnsupportedFormatError(
            f"unknown point cloud extension {suffix or '(none)'!r}; expected one of {', '.join(sorted(READERS))}", path
        )
    if not path.is_file():
        raise InputError("no such file", path)
    crop = None
    if crop_radius is not None:
        if crop_centre_world is None:
            raise InputError("a crop radius needs a crop centre", path)
        crop = Crop(tuple(float(c) for c in crop_centre_world), float(crop_radius))
    return READERS[suffix](path, crop=crop)


def write_cloud(path: str | Path, cloud: PointCloud, **options) -> None:
    """Write LAS/LAZ, binary PLY or NPZ (by extension), atomically; options go to the writer
    (LAS: scale, creation_date)."""
    path = Path(path)
    suffix = cloud_suffix(path)
    if suffix not in WRITERS:
        raise UnsupportedFormatError(
            f"cannot write {suffix or '(none)'!r} clouds; expected one of {', '.join(sorted(WRITERS))}", path
        )
    with atomic_path(path) as tmp:
        WRITERS[suffix](tmp, cloud, **options)
