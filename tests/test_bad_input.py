"""Bad files give an InputError naming the file and the problem, never a silently wrong cloud."""
import numpy as np
import pytest

from roadreg.cloud import PointCloud
from roadreg.errors import FormatError, InputError, UnsupportedFormatError
from roadreg.io import read_cloud, write_cloud
from roadreg.io.pcd import write_pcd


@pytest.fixture
def small(rng):
    return PointCloud.from_world(rng.uniform(-5, 5, size=(500, 3)), intensity=np.ones(500, np.float32))


def truncate(path, keep_fraction=0.6):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep_fraction)])


@pytest.mark.parametrize("name", ["t.las", "t.laz", "t.ply", "t.npz"])
def test_truncated_written_files(tmp_path, small, name):
    path = tmp_path / name
    write_cloud(path, small)
    truncate(path)
    with pytest.raises(InputError, match=name):
        read_cloud(path)


@pytest.mark.parametrize("data", ["binary", "binary_compressed", "ascii"])
def test_truncated_pcd(tmp_path, small, data):
    path = tmp_path / f"t_{data}.pcd"
    write_pcd(path, small, data)
    truncate(path, 0.7)
    with pytest.raises(FormatError, match=f"t_{data}.pcd: .*(truncated|found)"):
        read_cloud(path)


def test_truncated_kitti_bin(tmp_path):
    (tmp_path / "s.bin").write_bytes(np.zeros(4 * 10 + 2, "<f4").tobytes()[:-6])
    with pytest.raises(FormatError, match=r"s.bin: KITTI .bin file size 162 is not a multiple of 16"):
        read_cloud(tmp_path / "s.bin")


@pytest.mark.parametrize("name, content, match", [
    ("m.ply", b"plx\nformat ascii 1.0\n", "wrong magic"),
    ("m.las", b"LASX" + bytes(400), "not a readable LAS/LAZ file"),
    ("m.pcd", b"hello world\n" * 3, "wrong magic or header"),
    ("m.npz", b"PK\x03\x04garbage", "not a readable NPZ"),
])
def test_wrong_magic(tmp_path, name, content, match):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(FormatError, match=f"{name}: {match}"):
        read_cloud(tmp_path / name)


def test_pcd_header_size_mismatch(tmp_path):
    head = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 5\nHEIGHT 1\nPOINTS 5\nDATA ascii\n"
    (tmp_path / "a.pcd").write_text(head + "1 2 3\n4 5 6\n")
    with pytest.raises(FormatError, match="header says 5 points of 3 values, found 2 points"):
        read_cloud(tmp_path / "a.pcd")
    (tmp_path / "b.pcd").write_text(head.replace("SIZE 4 4 4", "SIZE 4 4") + "1 2 3\n")
    with pytest.raises(FormatError, match="3 FIELDS but 2 SIZE"):
        read_cloud(tmp_path / "b.pcd")


def test_ply_header_count_mismatch(tmp_path):
    head = b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    (tmp_path / "v.ply").write_bytes(head + np.zeros(30, "<f4").tobytes())
    with pytest.raises(FormatError, match="expected 1200 bytes of vertex data .*found 120"):
        read_cloud(tmp_path / "v.ply")


def test_zero_points(tmp_path):
    (tmp_path / "e.bin").write_bytes(b"")
    with pytest.raises(FormatError, match="e.bin: .*empty"):
        read_cloud(tmp_path / "e.bin")
    head = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    (tmp_path / "e.ply").write_text(head)
    with pytest.raises(InputError, match="e.ply: cloud has no usable points"):
        read_cloud(tmp_path / "e.ply")


@pytest.mark.parametrize("point_format", [0, 3])  # 3 carries RGB, whose parts were once joined unchecked
def test_las_with_no_points(tmp_path, point_format):
    laspy = pytest.importorskip("laspy")
    laspy.LasData(laspy.LasHeader(point_format=point_format, version="1.2")).write(tmp_path / "e.las")
    with pytest.raises(InputError, match="e.las: the file holds no points"):
        read_cloud(tmp_path / "e.las")


def test_all_nan_is_an_error_not_an_empty_cloud(tmp_path, caplog):
    np.full((10, 4), np.nan, "<f4").tofile(tmp_path / "n.bin")
    with pytest.raises(InputError, match=r"no usable points \(10 read, 10 non-finite\)"):
        read_cloud(tmp_path / "n.bin")
    assert not caplog.records  # the error is the one line: no warning about the dropped points before it


def test_ply_without_xyz(tmp_path):
    head = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n"
    (tmp_path / "p.ply").write_text(head)
    with pytest.raises(FormatError, match="p.ply: PLY vertex element has no z property"):
        read_cloud(tmp_path / "p.ply")


def test_unknown_extension_and_missing_file(tmp_path):
    (tmp_path / "c.xyz").write_text("1 2 3\n")
    with pytest.raises(UnsupportedFormatError, match=r"c.xyz: unknown point cloud extension '.xyz'"):
        read_cloud(tmp_path / "c.xyz")
    with pytest.raises(InputError, match="nope.laz: no such file"):
        read_cloud(tmp_path / "nope.laz")


def test_crop_that_keeps_nothing(tmp_path, small):
    write_cloud(tmp_path / "c.laz", small)
    with pytest.raises(InputError, match=r"no points within 1.0 m"):
        read_cloud(tmp_path / "c.laz", crop_centre_world=(1000.0, 0.0, 0.0), crop_radius=1.0)


def test_failed_write_keeps_the_old_file(tmp_path, small, monkeypatch):
    path = tmp_path / "keep.laz"
    write_cloud(path, small)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    import roadreg.io.clouds as clouds

    monkeypatch.setitem(clouds.WRITERS, ".laz", boom)
    with pytest.raises(RuntimeError):
        write_cloud(path, small)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.laz"]  # no temporary left behind


def test_outputs_that_cannot_be_written_are_named(tmp_path, small):
    from roadreg.io.atomic import write_text

    (tmp_path / "notes.txt").write_text("kept")
    with pytest.raises(InputError, match=r"notes.txt: is a file, not a folder"):
        write_text(tmp_path / "notes.txt" / "sub" / "result.json", "{}")
    (tmp_path / "out.laz").mkdir()
    with pytest.raises(InputError, match=r"out.laz: could not write: Is a directory"):
        write_cloud(tmp_path / "out.laz", small)  # a folder where the file should go
    assert (tmp_path / "notes.txt").read_text() == "kept" and (tmp_path / "out.laz").is_dir()
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["notes.txt", "out.laz"]  # no temporary left behind
    from roadreg.pipeline import run_batch

    with pytest.raises(InputError, match=r"notes.txt: is a file, not a folder"):  # before the manifest is read
        run_batch(tmp_path / "missing-manifest.json", tmp_path / "notes.txt" / "batch")
