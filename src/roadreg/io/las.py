"""LAS/LAZ clouds through laspy (+lazrs), read by chunks with an optional crop."""
from __future__ import annotations

import datetime
from pathlib import Path

import laspy
import lazrs
import numpy as np

from roadreg.cloud import PointCloud
from roadreg.errors import FormatError, InputError
from roadreg.io.common import Crop, empty_crop_error, finish_cloud, rgb_to_uint8

# Extra-bytes dimension holding float intensity that does not fit LAS's uint16.
FLOAT_INTENSITY_DIM = "intensity_float"
DEFAULT_CHUNK = 1_000_000


def read_las(path: str | Path, crop: Crop | None = None, chunk_size: int = DEFAULT_CHUNK) -> PointCloud:
    """Read a LAS/LAZ file chunk by chunk, keeping only points inside `crop` when given.

    Coordinates are scaled to float64 per chunk, so peak memory is one chunk plus
    the kept points. RGB is detected as 8- or 16-bit from the whole file's maximum.
    """
    try:
        reader = laspy.open(str(path))
    except (laspy.errors.LaspyException, ValueError, OSError) as exc:
        raise FormatError(f"not a readable LAS/LAZ file ({exc})", path) from exc
    xyz_parts, rgb_parts, int_parts = [], [], []
    n_dropped = 0
    rgb_max = 0
    with reader:
        header = reader.header
        dims = set(header.point_format.dimension_names)
        has_rgb = {"red", "green", "blue"} <= dims
        has_float_int = FLOAT_INTENSITY_DIM in dims
        expected = int(header.point_count)
        seen = 0
        try:
            for chunk in reader.chunk_iterator(chunk_size):
                seen += len(chunk)
                xyz = np.stack([np.asarray(chunk.x), np.asarray(chunk.y), np.asarray(chunk.z)], axis=1)
                keep = np.all(np.isfinite(xyz), axis=1)
                n_dropped += int((~keep).sum())
                if crop is not None:
                    keep &= crop.mask(np.where(keep[:, None], xyz, 0.0))
                if has_rgb:
                    rgb = np.stack([np.asarray(chunk.red), np.asarray(chunk.green), np.asarray(chunk.blue)], axis=1)
                    if rgb.size:
                        rgb_max = max(rgb_max, int(rgb.max()))
                    rgb_parts.append(rgb[keep])
                intensity = np.asarray(chunk[FLOAT_INTENSITY_DIM] if has_float_int else chunk.intensity, dtype=np.float32)
                int_parts.append(intensity[keep])
                xyz_parts.append(xyz[keep])
        except (laspy.errors.LaspyException, lazrs.LazrsError, ValueError, OSError, EOFError) as exc:
            raise FormatError(f"file is truncated or corrupt after {seen} of {expected} points ({exc})", path) from exc
        if seen != expected:
            raise FormatError(f"file is truncated: header says {expected} points, found {seen}", path)
    if seen == 0:
        raise InputError("the file holds no points", path)
    xyz = np.concatenate(xyz_parts)
    if crop is not None and xyz.shape[0] == 0 and seen > n_dropped:
        raise empty_crop_error(path, crop, seen)
    rgb = rgb_to_uint8(np.concatenate(rgb_parts), sixteen_bit=rgb_max > 255) if has_rgb else None
    intensity = np.concatenate(int_parts)
    if not has_float_int and not np.any(intensity):
        intensity = None  # LAS always has the field; all zeros means the survey stored none
    return finish_cloud(path, xyz, rgb, intensity, crop=None, n_dropped=n_dropped,
                        origin=None if crop is None else np.round(np.asarray(crop.centre_world, dtype=np.float64)))


def write_las(path: str | Path, cloud: PointCloud, scale: float = 0.001, chunk_size: int = DEFAULT_CHUNK,
              creation_date: datetime.date | None = None) -> None:
    """Write LAS (or LAZ, by the .laz suffix) with `scale` m coordinate resolution, in chunks.

    creation_date: the header's date (default today); fix it for byte-identical files.

    The path must be a temporary one when atomicity matters (io.write_cloud does that).
    """
    point_format = 2 if cloud.rgb is not None else 0
    header = laspy.LasHeader(point_format=point_format, version="1.2")
    header.scales = np.array([scale, scale, scale])
    header.offsets = np.round(cloud.origin, 3)
    if creation_date is not None:
        header.creation_date = creation_date
    intensity = cloud.intensity
    needs_float = intensity is not None and not _fits_uint16(intensity)
    if needs_float:
        header.add_extra_dim(laspy.ExtraBytesParams(name=FLOAT_INTENSITY_DIM, type=np.float32))
    with laspy.open(str(path), mode="w", header=header, do_compress=str(path).lower().endswith(".laz")) as writer:
        for start in range(0, len(cloud), chunk_size):
            sl = slice(start, start + chunk_size)
            xyz = cloud.xyz_local[sl].astype(np.float64) + cloud.origin
            rec = laspy.ScaleAwarePointRecord.zeros(xyz.shape[0], header=header)
            rec.x, rec.y, rec.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
            if cloud.rgb is not None:
                rgb16 = cloud.rgb[sl].astype(np.uint16) * 257  # full 16-bit range, as the LAS spec asks
                rec.red, rec.green, rec.blue = rgb16[:, 0], rgb16[:, 1], rgb16[:, 2]
            if intensity is not None:
                rec.intensity = np.clip(np.round(intensity[sl]), 0, 65535).astype(np.uint16)
                if needs_float:
                    rec[FLOAT_INTENSITY_DIM] = intensity[sl]
            writer.write_points(rec)


def _fits_uint16(values: np.ndarray) -> bool:
    return bool(np.all((values >= 0) & (values <= 65535) & (values == np.round(values))))
