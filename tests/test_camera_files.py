
import numpy as np
import pytest

from roadreg.camera import Camera
from roadreg.errors import CameraError, InputError
from roadreg.io.cameras import read_camera, read_kitti_velo_to_cam2, write_camera

K = [[863.59, 0.1168, 621.67], [0.0, 863.10, 533.97], [0.0, 0.0, 1.0]]


def test_camera_json_round_trip(tmp_path):
    cam = Camera(1280, 1024, K, [-0.094, 0.095, -0.008, 8e-05, 6.5e-05])
    write_camera(tmp_path / "camera.json", cam)
    assert read_camera(tmp_path / "camera.json") == cam
    fish = Camera(1920, 1080, K, [0.1, 0.01, -0.002, 0.0005], "fisheye")
    write_camera(tmp_path / "f.json", fish)
    back = read_camera(tmp_path / "f.json")
    assert back == fish and back.model == "fisheye"


def test_opencv_filestorage_yaml(tmp_path):
    import cv2

    path = tmp_path / "calib.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1920)
    fs.write("image_height", 1200)
    fs.write("camera_matrix", np.array(K))
    fs.write("distortion_coefficients", np.array([[-0.3, 0.1, 0.001, 0.002, 0.004]]))
    fs.release()
    cam = read_camera(path)
    assert cam.size == (1920, 1200)
    assert np.allclose(cam.K, K) and np.allclose(cam.dist, [-0.3, 0.1, 0.001, 0.002, 0.004])


ROS1 = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0.0, 320.5, 0.0, 501.0, 240.5, 0.0, 0.0, 1.0]
distortion_model: {model}
distortion_coefficients:
  rows: 1
  cols: {n}
  data: [{dist}]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
"""

ROS2_MSG = """header:
  frame_id: camera
height: 480
width: 640
distortion_model: "plumb_bob"
d: [-0.1, 0.01, 0.001, -0.001, 0.0]
k: [500.0, 0.0, 320.5, 0.0, 501.0, 240.5, 0.0, 0.0, 1.0]
"""


def test_ros_camera_info_yaml(tmp_path):
    p = tmp_path / "ros.yaml"
    p.write_text(ROS1.format(model="plumb_bob", n=5, dist="-0.1, 0.01, 0.001, -0.001, 0.0"))
    cam = read_camera(p)
    assert cam.size == (640, 480) and cam.model == "pinhole"
    assert np.allclose(cam.K, [[500, 0, 320.5], [0, 501, 240.5], [0, 0, 1]])
    assert np.allclose(cam.dist, [-0.1, 0.01, 0.001, -0.001, 0.0])
    p.write_text(ROS1.format(model="equidistant", n=4, dist="0.1, 0.01, 0.001, -0.001"))
    assert read_camera(p).model == "fisheye"
    p2 = tmp_path / "msg.yml"
    p2.write_text(ROS2_MSG)
    assert read_camera(p2) == read_camera(p).__class__(640, 480, cam.K, cam.dist)


def test_kitti_calib(tmp_path):
    P2 = "7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03"
    text = (
        "P0: 7.215377e+02 0 6.095593e+02 0 0 7.215377e+02 1.728540e+02 0 0 0 1 0\n"
        f"P2: {P2}\n"
        "R0_rect: 9.999239e-01 9.837760e-03 -7.445048e-03 -9.869795e-03 9.999421e-01 -4.278459e-03 7.402527e-03 4.351614e-03 9.999631e-01\n"
        "Tr_velo_to_cam: 7.533745e-03 -9.999714e-01 -6.166020e-04 -4.069766e-03 1.480249e-02 7.280733e-04 -9.998902e-01 -7.631618e-02 9.998621e-01 7.523790e-03 1.480755e-02 -2.717806e-01\n"
    )
    path = tmp_path / "000000.txt"
    path.write_text(text)
    cam = read_camera(path, image_size=(1242, 375))
    assert cam.size == (1242, 375) and np.isclose(cam.fx, 721.5377) and np.isclose(cam.cx, 609.5593)
    T = read_kitti_velo_to_cam2(path)
    # P2 @ [R0 Tr] and K @ T agree on a lidar point 20 m ahead.
    X = np.array([20.0, 1.0, -1.0, 1.0])
    P = np.array(P2.split(), float).reshape(3, 4)
    R0 = np.eye(4)
    R0[:3, :3] = np.array(text.split("R0_rect:")[1].split("\n")[0].split(), float).reshape(3, 3)
    Tr = np.eye(4)
    Tr[:3] = np.array(text.split("Tr_velo_to_cam:")[1].split(), float).reshape(3, 4)
    a = P @ R0 @ Tr @ X
    b = cam.K @ (T @ X)[:3]
    assert np.allclose(a[:2] / a[2], b[:2] / b[2], atol=1e-9)
    with pytest.raises(CameraError, match="carry no image size"):
        read_camera(path)


@pytest.mark.parametrize("name, content, match", [
    ("a.json", "{", "a.json: not valid JSON"),
    ("b.json", '{"width": 10}', "b.json: camera.json lacks height, K"),
    ("c.json", '{"width": 10, "height": 10, "K": [[1,0,0],[0,1,0],[0,0,1]], "dist": [1, 2, 3]}', "c.json: pinhole distortion"),
    ("d.yaml", "foo: 1\n", "d.yaml: no 3x3 camera_matrix"),
    ("w.json", '{"width": 320.5, "height": 240, "K": [[1,0,0],[0,1,0],[0,0,1]]}', "w.json: width and height must"),
    ("e.cam", "x", "unknown camera file extension"),
])
def test_bad_camera_files(tmp_path, name, content, match):
    (tmp_path / name).write_text(content)
    with pytest.raises(CameraError, match=match):
        read_camera(tmp_path / name)


def test_missing_camera_file(tmp_path):
    with pytest.raises(InputError, match="nope.json: no such file"):
        read_camera(tmp_path / "nope.json")
