"""Every reader and writer, on files written the way other tools write them."""
import struct

import laspy
import numpy as np
import pytest

from roadreg.cloud import PointCloud
from roadreg.io import read_cloud, write_cloud
from roadreg.io import lzf
from roadreg.io.pcd import write_pcd

UTM = np.array([692571.93, 5339110.80, 412.37])


@pytest.fixture
def cloud(rng):
    n = 2000
    xyz = UTM + rng.uniform(-200, 200, size=(n, 3))
    return PointCloud.from_world(xyz, rgb=rng.integers(0, 256, size=(n, 3)).astype(np.uint8),
                                 intensity=rng.integers(0, 4000, size=n).astype(np.float32))


@pytest.mark.parametrize("name", ["c.las", "c.laz", "c.ply", "c.npz"])
def test_writers_round_trip_to_a_millimetre(tmp_path, cloud, name):
    write_cloud(tmp_path / name, cloud)
    back = read_cloud(tmp_path / name)
    assert len(back) == len(cloud)
    # LAS stores 1 mm integers (0.5 mm rounding) on top of the float32 local ulp (1.5e-5 m at 200 m).
    assert np.abs(back.xyz_world - cloud.xyz_world).max() <= 0.5e-3 + 2e-5
    assert np.array_equal(back.rgb, cloud.rgb)
    assert np.array_equal(back.intensity, cloud.intensity)


def test_las_float_intensity_survives(tmp_path, cloud):
    cloud.intensity = cloud.intensity / 4000.0
    write_cloud(tmp_path / "f.laz", cloud)
    assert np.array_equal(read_cloud(tmp_path / "f.laz").intensity, cloud.intensity)


@pytest.mark.parametrize("sixteen", [False, True])
def test_las_rgb_depth_is_detected(tmp_path, sixteen):
    header = laspy.LasHeader(point_format=3, version="1.4")
    header.scales = [0.01] * 3
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0])
    values = np.array([[10, 200, 255], [0, 128, 64]], np.uint16)
    stored = values * 257 if sixteen else values
    las.red, las.green, las.blue = stored.T
    las.write(tmp_path / "rgb.las")
    assert np.array_equal(read_cloud(tmp_path / "rgb.las").rgb, values)


def _ply_bytes(xyz, rgb, intensity, fmt, coord_type, extra_element=False):
    endian = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    ctype = {"float": "f4", "double": "f8"}[coord_type]
    lines = ["ply", f"format {fmt} 1.0", "comment made by a test"]
    if extra_element:
        lines += ["element camera 1", "property float k"]
    lines += [f"element vertex {len(xyz)}", f"property {coord_type} x", f"property {coord_type} y",
              f"property {coord_type} z", "property uchar red", "property uchar green", "property uchar blue",
              "property float intensity", "element face 0", "property list uchar int vertex_indices", "end_header"]
    head = ("\n".join(lines) + "\n").encode()
    if endian is None:
        rows = "".join(f"{float(a)!r} {float(b)!r} {float(c)!r} {r} {g} {bl} {float(i)!r}\n" for (a, b, c), (r, g, bl), i in zip(xyz, rgb, intensity))
        return head + (b"0.5\n" if extra_element else b"") + rows.encode()
    dt = np.dtype([("x", endian + ctype), ("y", endian + ctype), ("z", endian + ctype), ("r", "u1"), ("g", "u1"),
                   ("b", "u1"), ("i", endian + "f4")])
    rec = np.empty(len(xyz), dt)
    rec["x"], rec["y"], rec["z"] = xyz.T
    rec["r"], rec["g"], rec["b"] = rgb.T
    rec["i"] = intensity
    pre = np.array([0.5], endian + "f4").tobytes() if extra_element else b""
    return head + pre + rec.tobytes()


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
@pytest.mark.parametrize("coord_type", ["float", "double"])
def test_ply_variants(tmp_path, rng, fmt, coord_type):
    xyz = rng.uniform(-50, 50, size=(300, 3)) + (UTM if coord_type == "double" else 0)
    rgb = rng.integers(0, 256, size=(300, 3))
    inten = rng.uniform(0, 1, 300).astype(np.float32)
    path = tmp_path / "v.ply"
    path.write_bytes(_ply_bytes(xyz, rgb, inten, fmt, coord_type, extra_element=True))
    c = read_cloud(path)
    tol = 1e-5  # float32 local coordinates within 50 m of the origin: ulp 4e-6 m
    assert np.abs(c.xyz_world - xyz).max() < tol
    assert np.array_equal(c.rgb, rgb) and np.allclose(c.intensity, inten, atol=1e-7)


def test_pcd_variants(tmp_path, cloud):
    for data in ("ascii", "binary", "binary_compressed"):
        path = tmp_path / f"{data}.pcd"
        write_pcd(path, cloud, data)
        back = read_cloud(path)
        assert np.abs(back.xyz_world - cloud.xyz_world).max() < 1e-6, data
        assert np.array_equal(back.rgb, cloud.rgb) and np.array_equal(back.intensity, cloud.intensity)


def test_pcd_padding_and_multi_count_fields(tmp_path, rng):
    n = 50
    xyz = rng.uniform(-10, 10, size=(n, 3)).astype(np.float32)
    normal = rng.normal(size=(n, 3)).astype(np.float32)
    inten = rng.uniform(0, 255, n).astype(np.float32)
    rgb = rng.integers(0, 256, size=(n, 3)).astype(np.uint32)
    packed = ((rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]).view(np.float32)
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("pad", "u1", (4,)), ("normal", "<f4", (3,)),
                   ("intensity", "<f4"), ("rgb", "<f4")])
    rec = np.empty(n, dt)
    rec["x"], rec["y"], rec["z"] = xyz.T
    rec["pad"] = 7
    rec["normal"], rec["intensity"], rec["rgb"] = normal, inten, packed
    head = ("VERSION .7\nFIELDS x y z _ normal intensity rgb\nSIZE 4 4 4 1 4 4 4\nTYPE F F F U F F F\n"
            f"COUNT 1 1 1 4 3 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n")
    (tmp_path / "b.pcd").write_bytes((head + "DATA binary\n").encode() + rec.tobytes())
    soa = b"".join(np.ascontiguousarray(rec[name]).tobytes() for name in dt.names)
    blob = lzf.compress_literal(soa)
    (tmp_path / "c.pcd").write_bytes((head + "DATA binary_compressed\n").encode()
                                     + struct.pack("<II", len(blob), len(soa)) + blob)
    ascii_rows = "\n".join(
        " ".join([*(repr(float(v)) for v in xyz[i]), "7 7 7 7", *(repr(float(v)) for v in normal[i]),
                  repr(float(inten[i])), repr(float(packed[i]))]) for i in range(n))
    (tmp_path / "a.pcd").write_text(head + "DATA ascii\n" + ascii_rows + "\n")
    for name in ("a.pcd", "b.pcd", "c.pcd"):
        c = read_cloud(tmp_path / name)
        assert np.allclose(c.xyz_world, xyz, atol=1e-6), name
        assert np.array_equal(c.rgb, rgb.astype(np.uint8)), name
        assert np.allclose(c.intensity, inten), name


def test_lzf_back_references():
    # A hand-made stream: literal "abc", then a back-reference of length 9 at distance 3 (overlapping).
    stream = bytes([2]) + b"abc" + bytes([(7 << 5) | 0, 0, 2])
    assert lzf.decompress(stream, 3 + 9 + 2 - 2) == b"abc" + b"abcabcabc"
    with pytest.raises(lzf.LZFError):
        lzf.decompress(stream, 20)


def test_kitti_and_nuscenes_bins(tmp_path, rng):
    pts = rng.uniform(-80, 80, size=(100, 4)).astype("<f4")
    pts.tofile(tmp_path / "000001.bin")
    k = read_cloud(tmp_path / "000001.bin")
    assert np.allclose(k.xyz_world, pts[:, :3], atol=1e-5) and np.array_equal(k.intensity, pts[:, 3])
    pts5 = rng.uniform(-80, 80, size=(100, 5)).astype("<f4")
    pts5.tofile(tmp_path / "sweep.pcd.bin")
    n = read_cloud(tmp_path / "sweep.pcd.bin")
    assert np.allclose(n.xyz_world, pts5[:, :3], atol=1e-5) and np.array_equal(n.intensity, pts5[:, 3])


def test_nonfinite_points_are_dropped_and_counted(tmp_path, rng):
    pts = rng.uniform(-10, 10, size=(20, 4)).astype("<f4")
    pts[3, 0] = np.nan
    pts[7, 2] = np.inf
    pts[9, 1] = -np.inf
    pts.tofile(tmp_path / "x.bin")
    c = read_cloud(tmp_path / "x.bin")
    assert len(c) == 17 and c.n_dropped_nonfinite == 3
    assert np.isfinite(c.xyz_local).all()


def test_crop_while_reading(tmp_path, cloud):
    write_cloud(tmp_path / "c.laz", cloud)
    centre = cloud.xyz_world[0]
    part = read_cloud(tmp_path / "c.laz", crop_centre_world=centre, crop_radius=100.0)
    expected = np.linalg.norm(cloud.xyz_world - centre, axis=1) <= 100.0
    assert len(part) == int(expected.sum())
    assert np.allclose(part.origin, np.round(centre))


@pytest.mark.parametrize("name", ["c.laz", "c.ply", "c.npz"])
def test_a_field_that_is_the_same_for_every_point_is_dropped(tmp_path, rng, name, caplog):
    """Black RGB or one intensity carries no appearance: rendered, it would be a flat view that matches nothing."""
    xyz = rng.uniform(0, 10, (200, 3))
    write_cloud(tmp_path / name, PointCloud.from_world(xyz, rgb=np.zeros((200, 3), np.uint8),
                                                       intensity=np.full(200, 7.0, np.float32)))
    back = read_cloud(tmp_path / name)
    assert back.rgb is None and back.intensity is None
    assert "every point has the same colour [0, 0, 0]" in caplog.text
    assert "every point has the same intensity 7.0" in caplog.text
    rgb = np.zeros((200, 3), np.uint8)
    rgb[0] = 1  # one point differs: the field is kept
    write_cloud(tmp_path / name, PointCloud.from_world(xyz, rgb=rgb, intensity=np.arange(200, dtype=np.float32)))
    back = read_cloud(tmp_path / name)
    assert back.rgb is not None and back.intensity is not None
