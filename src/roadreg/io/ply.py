"""PLY clouds: ascii, binary little and big endian; float or double coordinates."""
from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roadreg.cloud import PointCloud
from roadreg.errors import FormatError, UnsupportedFormatError
from roadreg.io.common import Crop, finish_cloud, read_exact, rgb_to_uint8

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_MAX_HEADER = 1 << 20


@dataclass
class _Element:
    name: str
    count: int
    properties: list[tuple[str, str]]  # (name, numpy type code); list properties: type "list:<count>:<item>"


def _parse_header(f, path: Path) -> tuple[str, list[_Element]]:
    if f.read(4) not in (b"ply\n", b"ply\r"):
        raise FormatError("wrong magic: a PLY file starts with 'ply'", path)
    fmt, elements = None, []
    read = 4
    while True:
        line = f.readline()
        read += len(line)
        if not line or read > _MAX_HEADER:
            raise FormatError("PLY header has no 'end_header' line", path)
        words = line.decode("ascii", errors="replace").split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "end_header":
            break
        if words[0] == "format":
            if len(words) < 2 or words[1] not in _FORMATS:
                raise FormatError(f"unknown PLY format line {line.strip()!r}", path)
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].lstrip("-").isdigit():
                raise FormatError(f"bad element line {line.strip()!r}", path)
            elements.append(_Element(words[1], int(words[2]), []))
        elif words[0] == "property":
            if not elements:
                raise FormatError("property before any element in PLY header", path)
            if words[1] == "list":
                if len(words) != 5 or words[2] not in _TYPES or words[3] not in _TYPES:
                    raise FormatError(f"bad list property {line.strip()!r}", path)
                elements[-1].properties.append((words[4], f"list:{_TYPES[words[2]]}:{_TYPES[words[3]]}"))
            else:
                if len(words) != 3 or words[1] not in _TYPES:
                    raise FormatError(f"bad property line {line.strip()!r}", path)
                elements[-1].properties.append((words[2], _TYPES[words[1]]))
    if fmt is None:
        raise FormatError("PLY header has no format line", path)
    return fmt, elements


def read_ply(path: str | Path, crop: Crop | None = None) -> PointCloud:
    """Read the `vertex` element of a PLY file: x, y, z and optional red/green/blue, intensity."""
    path = Path(path)
    with open(path, "rb") as f:
        fmt, elements = _parse_header(f, path)
        vertex = next((e for e in elements if e.name == "vertex"), None)
        if vertex is None:
            raise FormatError("PLY file has no 'vertex' element", path)
        names = [n for n, _ in vertex.properties]
        missing = [c for c in "xyz" if c not in names]
        if missing:
            raise FormatError(f"PLY vertex element has no {'/'.join(missing)} property (found {', '.join(names)})", path)
        if any(t.startswith("list:") for _, t in vertex.properties):
            raise UnsupportedFormatError("PLY vertex element with list properties is not supported", path)
        for e in elements:
            if e is vertex:
                break
            _skip_element(f, e, fmt, path)
        data = _read_vertices(f, vertex, fmt, path)
    xyz = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float64)
    rgb = None
    for r, g, b in (("red", "green", "blue"), ("r", "g", "b")):
        if {r, g, b} <= set(names):
            rgb = rgb_to_uint8(np.stack([data[r], data[g], data[b]], axis=1), sixteen_bit=data[r].dtype.itemsize > 1)
            break
    intensity = None
    for name in ("intensity", "scalar_intensity", "reflectance", "scalar_Intensity"):
        if name in names:
            intensity = data[name].astype(np.float32)
            break
    return finish_cloud(path, xyz, rgb, intensity, crop=crop)


def _vertex_dtype(element: _Element, endian: str) -> np.dtype:
    return np.dtype([(n, endian + t) for n, t in element.properties])


def _read_vertices(f, vertex: _Element, fmt: str, path: Path) -> np.ndarray:
    endian = _FORMATS[fmt]
    if endian is None:
        dtype = _vertex_dtype(vertex, "<")
        if vertex.count == 0:
            return np.empty(0, dtype=dtype)
        lines = []
        for i in range(vertex.count):
            line = f.readline()
            if not line:
                raise FormatError(f"file is truncated: header says {vertex.count} vertices, found {i}", path)
            lines.append(line)
        try:
            table = np.loadtxt(io.BytesIO(b"".join(lines)), dtype=np.float64, ndmin=2,
                               usecols=range(len(vertex.properties)))
        except ValueError as exc:
            raise FormatError(f"bad ascii vertex data ({exc})", path) from exc
        out = np.empty(vertex.count, dtype=dtype)
        for j, (name, _) in enumerate(vertex.properties):
            out[name] = table[:, j]
        return out
    dtype = _vertex_dtype(vertex, endian)
    raw = read_exact(f, vertex.count * dtype.itemsize, path, f"vertex data ({vertex.count} vertices)")
    return np.frombuffer(raw, dtype=dtype)


def _skip_element(f, element: _Element, fmt: str, path: Path) -> None:
    """Skip an element that precedes `vertex` (rare, but legal)."""
    endian = _FORMATS[fmt]
    if endian is None:
        for _ in range(element.count):
            if not f.readline():
                raise FormatError(f"file is truncated inside element {element.name!r}", path)
        return
    if any(t.startswith("list:") for _, t in element.properties):
        raise UnsupportedFormatError(f"binary PLY with list element {element.name!r} before 'vertex'", path)
    read_exact(f, element.count * _vertex_dtype(element, endian).itemsize, path, f"element {element.name!r}")


def write_ply(path: str | Path, cloud: PointCloud, double: bool = True) -> None:
    """Binary little-endian PLY with x, y, z (double by default: world coordinates stay exact)."""
    ct = "<f8" if double else "<f4"
    fields = [("x", ct), ("y", ct), ("z", ct)]
    props = [f"property {'double' if double else 'float'} {c}" for c in "xyz"]
    if cloud.rgb is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        props += ["property uchar red", "property uchar green", "property uchar blue"]
    if cloud.intensity is not None:
        fields.append(("intensity", "<f4"))
        props.append("property float intensity")
    rec = np.empty(len(cloud), dtype=np.dtype(fields))
    xyz = cloud.xyz_world
    rec["x"], rec["y"], rec["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    if cloud.rgb is not None:
        rec["red"], rec["green"], rec["blue"] = cloud.rgb[:, 0], cloud.rgb[:, 1], cloud.rgb[:, 2]
    if cloud.intensity is not None:
        rec["intensity"] = cloud.intensity
    header = "\n".join(
        ["ply", "format binary_little_endian 1.0", "comment written by roadreg", f"element vertex {len(cloud)}", *props, "end_header"]
    ) + "\n"
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(rec.tobytes())
