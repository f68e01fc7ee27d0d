"""PCD clouds (PCL): ascii, binary and binary_compressed, padded and multi-count fields."""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roadreg.cloud import PointCloud
from roadreg.errors import FormatError, UnsupportedFormatError
from roadreg.io import lzf
from roadreg.io.common import Crop, finish_cloud, read_exact

_TYPE_CODES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8",
               ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


@dataclass
class PCDHeader:
    fields: list[str]
    sizes: list[int]
    types: list[str]
    counts: list[int]
    points: int
    data: str

    def dtype(self) -> np.dtype:
        """Interleaved record dtype; multi-count fields become sub-arrays, '_' padding gets a unique name."""
        parts = []
        for i, (name, size, typ, count) in enumerate(zip(self.fields, self.sizes, self.types, self.counts)):
            code = "<" + _TYPE_CODES[(typ, size)]
            key = f"_pad{i}" if name == "_" else name
            parts.append((key, code) if count == 1 else (key, code, (count,)))
        return np.dtype(parts)


def _parse_header(f, path: Path) -> PCDHeader:
    values: dict[str, list[str]] = {}
    for _ in range(64):
        line = f.readline()
        if not line:
            break
        text = line.decode("ascii", errors="replace").strip()
        if not text or text.startswith("#"):
            continue
        key, *rest = text.split()
        values[key.upper()] = rest
        if key.upper() == "DATA":
            break
    if "FIELDS" not in values or "DATA" not in values:
        raise FormatError("wrong magic or header: a PCD header needs FIELDS ... DATA lines", path)
    fields = values["FIELDS"]
    n = len(fields)
    try:
        sizes = [int(s) for s in values.get("SIZE", [])]
        types = [t.upper() for t in values.get("TYPE", [])]
        counts = [int(c) for c in values.get("COUNT", ["1"] * n)]
        if "POINTS" in values:
            points = int(values["POINTS"][0])
        else:
            points = int(values["WIDTH"][0]) * int(values.get("HEIGHT", ["1"])[0])
    except (ValueError, KeyError, IndexError) as exc:
        raise FormatError(f"bad PCD header value ({exc})", path) from exc
    if not (len(sizes) == len(types) == len(counts) == n):
        raise FormatError(f"PCD header lists {n} FIELDS but {len(sizes)} SIZE, {len(types)} TYPE, {len(counts)} COUNT", path)
    for t, s in zip(types, sizes):
        if (t, s) not in _TYPE_CODES:
            raise FormatError(f"unsupported PCD field type {t}{s}", path)
    if points < 0:
        raise FormatError(f"negative POINTS {points}", path)
    data = values["DATA"][0].lower() if values["DATA"] else ""
    if data not in ("ascii", "binary", "binary_compressed"):
        raise UnsupportedFormatError(f"PCD DATA {data!r} is not ascii, binary or binary_compressed", path)
    return PCDHeader(fields, sizes, types, counts, points, data)


def read_pcd(path: str | Path, crop: Crop | None = None) -> PointCloud:
    """Read x, y, z and, when present, intensity and rgb/rgba (packed) from a PCD file."""
    path = Path(path)
    with open(path, "rb") as f:
        header = _parse_header(f, path)
        missing = [c for c in "xyz" if c not in header.fields]
        if missing:
            raise FormatError(f"PCD has no {'/'.join(missing)} field (fields: {' '.join(header.fields)})", path)
        dtype = header.dtype()
        if header.data == "ascii":
            rec = _read_ascii(f, header, dtype, path)
        elif header.data == "binary":
            raw = read_exact(f, header.points * dtype.itemsize, path, f"binary point data ({header.points} points)")
            rec = np.frombuffer(raw, dtype=dtype)
        else:
            rec = _read_compressed(f, header, dtype, path)
    xyz = np.stack([_scalar(rec, "x"), _scalar(rec, "y"), _scalar(rec, "z")], axis=1).astype(np.float64)
    intensity = None
    for name in ("intensity", "reflectance", "i"):
        if name in header.fields:
            intensity = _scalar(rec, name).astype(np.float32)
            break
    rgb = None
    for name in ("rgb", "rgba"):
        if name in header.fields:
            packed = np.ascontiguousarray(_scalar(rec, name))
            as_u32 = packed.view(np.uint32) if packed.dtype.itemsize == 4 else packed.astype(np.uint32)
            rgb = np.stack([(as_u32 >> 16) & 255, (as_u32 >> 8) & 255, as_u32 & 255], axis=1).astype(np.uint8)
            break
    return finish_cloud(path, xyz, rgb, intensity, crop=crop)


def _scalar(rec: np.ndarray, name: str) -> np.ndarray:
    col = rec[name]
    return col[:, 0] if col.ndim == 2 else col


def _read_ascii(f, header: PCDHeader, dtype: np.dtype, path: Path) -> np.ndarray:
    width = sum(header.counts)
    text = f.read()
    try:
        flat = np.array(text.split(), dtype=np.float64)
    except ValueError as exc:
        raise FormatError(f"bad ascii point data ({exc})", path) from exc
    if flat.size != header.points * width:
        found = flat.size / width if width else 0
        raise FormatError(f"header says {header.points} points of {width} values, found {found:g} points", path)
    table = flat.reshape(header.points, width)
    rec = np.empty(header.points, dtype=dtype)
    col = 0
    for i, (name, count) in enumerate(zip(header.fields, header.counts)):
        key = f"_pad{i}" if name == "_" else name
        if name in ("rgb", "rgba") and count == 1 and header.types[i] == "F":
            # PCL writes packed colour in ascii as the float whose bits hold 0x00RRGGBB.
            rec[key] = table[:, col].astype(np.float32)
        elif count == 1:
            rec[key] = table[:, col]
        else:
            rec[key] = table[:, col:col + count]
        col += count
    return rec


def _read_compressed(f, header: PCDHeader, dtype: np.dtype, path: Path) -> np.ndarray:
    compressed_size, size = struct.unpack("<II", read_exact(f, 8, path, "compressed-size header"))
    expected = header.points * dtype.itemsize
    if size != expected:
        raise FormatError(f"compressed block holds {size} bytes, header fields need {expected}", path)
    blob = read_exact(f, compressed_size, path, "compressed point data")
    try:
        raw = lzf.decompress(blob, size)
    except lzf.LZFError as exc:
        raise FormatError(f"corrupt LZF data ({exc})", path) from exc
    # binary_compressed stores each field's column contiguously (structure of arrays).
    rec = np.empty(header.points, dtype=dtype)
    offset = 0
    for name in dtype.names:
        field = dtype.fields[name][0]
        nbytes = field.itemsize * header.points
        rec[name] = np.frombuffer(raw, dtype=field.base, count=header.points * max(1, int(np.prod(field.shape))),
                                  offset=offset).reshape((header.points, *field.shape))
        offset += nbytes
    return rec


def write_pcd(path: str | Path, cloud: PointCloud, data: str = "binary") -> None:
    """Write x y z (float64 world values) [intensity] [rgb] as ascii, binary or binary_compressed PCD."""
    fields = [("x", "F", 8), ("y", "F", 8), ("z", "F", 8)]
    if cloud.intensity is not None:
        fields.append(("intensity", "F", 4))
    if cloud.rgb is not None:
        fields.append(("rgb", "U", 4))
    dtype = np.dtype([(n, "<" + _TYPE_CODES[(t, s)]) for n, t, s in fields])
    rec = np.empty(len(cloud), dtype=dtype)
    xyz = cloud.xyz_world
    rec["x"], rec["y"], rec["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    if cloud.intensity is not None:
        rec["intensity"] = cloud.intensity
    if cloud.rgb is not None:
        c = cloud.rgb.astype(np.uint32)
        rec["rgb"] = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
    head = "\n".join([
        "# .PCD v0.7 - Point Cloud Data file format", "VERSION 0.7",
        "FIELDS " + " ".join(n for n, _, _ in fields), "SIZE " + " ".join(str(s) for _, _, s in fields),
        "TYPE " + " ".join(t for _, t, _ in fields), "COUNT " + " ".join("1" for _ in fields),
        f"WIDTH {len(cloud)}", "HEIGHT 1", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {len(cloud)}", f"DATA {data}",
    ]) + "\n"
    with open(path, "wb") as f:
        f.write(head.encode("ascii"))
        if data == "ascii":
            cols = [rec[n].astype(np.float64) for n in dtype.names]
            np.savetxt(f, np.stack(cols, axis=1), fmt="%.17g")
        elif data == "binary":
            f.write(rec.tobytes())
        elif data == "binary_compressed":
            soa = b"".join(np.ascontiguousarray(rec[n]).tobytes() for n in dtype.names)
            blob = lzf.compress_literal(soa)
            f.write(struct.pack("<II", len(blob), len(soa)))
            f.write(blob)
        else:
            raise UnsupportedFormatError(f"PCD DATA {data!r} is not ascii, binary or binary_compressed", path)
