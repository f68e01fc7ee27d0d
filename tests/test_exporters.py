"""Exporters against hand-computed values, including the direction of each transform."""
import json

import numpy as np
import pytest

from roadreg.errors import InputError, PoseError
from roadreg.io.poses import export_pose, read_pose, to_colmap_line, to_dvlc_calib, to_matrix_text, to_opencv_yaml, write_pose
from roadreg.pose import Pose

S = np.sqrt(0.5)


@pytest.fixture
def pose():
    # World -> camera: rotate 90 deg about z, then translate by (1, 2, 3).
    T = np.array([[0.0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])
    return Pose(T)


def test_centre_is_minus_Rt_t(pose):
    # R^T = [[0,1,0],[-1,0,0],[0,0,1]]; -R^T t = -(2, -1, 3)
    assert np.allclose(pose.centre_world, [-2, 1, -3])


def test_colmap_line_is_world_to_camera_wxyz(pose):
    parts = to_colmap_line(pose, 7, 3, "cam.png").split()
    assert parts[0] == "7" and parts[-2] == "3" and parts[-1] == "cam.png"
    assert np.allclose([float(v) for v in parts[1:8]], [S, 0, 0, S, 1, 2, 3], atol=1e-15)


def test_dvlc_is_the_inverse_xyz_qxqyqzqw(pose):
    v = to_dvlc_calib(pose)["results"]["T_lidar_camera"]
    # camera in the lidar (world) frame: centre (-2, 1, -3), rotation -90 deg about z.
    assert np.allclose(v, [-2, 1, -3, 0, 0, -S, S], atol=1e-15)


def test_opencv_yaml_rvec_tvec(pose, tmp_path):
    import cv2

    path = tmp_path / "pose.yaml"
    path.write_text(to_opencv_yaml(pose))
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert np.allclose(fs.getNode("rvec").mat().ravel(), [0, 0, np.pi / 2], atol=1e-15)
    assert np.allclose(fs.getNode("tvec").mat().ravel(), [1, 2, 3])
    fs.release()


def test_matrix_text(pose):
    rows = [list(map(float, line.split())) for line in to_matrix_text(pose).splitlines()]
    assert np.array_equal(np.array(rows), pose.T_cam_from_world)


def test_pose_json_round_trip_and_atomic_export(pose, tmp_path):
    path = tmp_path / "p.json"
    write_pose(path, pose, note="x")
    d = json.loads(path.read_text())
    assert d["note"] == "x" and np.allclose(d["camera_centre"], [-2, 1, -3])
    assert np.allclose(np.array(d["T_world_from_cam"]) @ np.array(d["T_cam_from_world"]), np.eye(4))
    assert np.array_equal(read_pose(path).T_cam_from_world, pose.T_cam_from_world)
    for fmt in ("opencv-yaml", "colmap", "dvlc", "matrix"):
        export_pose(tmp_path / f"out.{fmt}", pose, fmt)
        assert (tmp_path / f"out.{fmt}").stat().st_size > 0
    with pytest.raises(InputError, match="unknown pose format"):
        export_pose(tmp_path / "x", pose, "nope")


def test_bad_pose_files(tmp_path):
    (tmp_path / "a.json").write_text("{")
    with pytest.raises(PoseError, match="a.json: not valid JSON"):
        read_pose(tmp_path / "a.json")
    (tmp_path / "b.json").write_text('{"foo": 1}')
    with pytest.raises(PoseError, match="no 'T_cam_from_world'"):
        read_pose(tmp_path / "b.json")
    (tmp_path / "c.json").write_text('{"T_cam_from_world": null, "reason": "too few inliers"}')
    with pytest.raises(PoseError, match="too few inliers"):
        read_pose(tmp_path / "c.json")
    (tmp_path / "d.json").write_text('{"T_cam_from_world": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}')
    with pytest.raises(PoseError, match="d.json: .*not a proper rotation"):
        read_pose(tmp_path / "d.json")
