import cv2
import numpy as np
import pytest

from roadreg.camera import Camera
from roadreg.errors import CameraError

K = np.array([[900.0, 0.0, 639.5], [0.0, 905.0, 511.5], [0.0, 0.0, 1.0]])
DISTS = {
    "none": ("pinhole", []),
    "k1k2p1p2": ("pinhole", [-0.12, 0.03, 0.001, -0.0007]),
    "five": ("pinhole", [-0.09, 0.09, -0.008, 8e-05, 6.5e-05]),
    "rational8": ("pinhole", [0.2, -0.1, 0.001, 0.0005, 0.01, 0.25, -0.08, 0.02]),
    "prism12": ("pinhole", [-0.1, 0.02, 0.001, 0.0005, 0.0, 0.0, 0.0, 0.0, 0.001, -0.0005, 0.0008, 0.0003]),
    "tilt14": ("pinhole", [-0.1, 0.02, 0.001, 0.0005, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, -0.005]),
    "fisheye": ("fisheye", [0.05, -0.01, 0.002, -0.0005]),
}


@pytest.fixture(params=list(DISTS))
def camera(request):
    model, dist = DISTS[request.param]
    return Camera(1280, 1024, K, dist, model)


def test_unproject_inverts_project(camera, rng):
    uv = rng.uniform([5, 5], [1275, 1019], size=(400, 2))
    rays = camera.unproject(uv)
    assert np.allclose(np.linalg.norm(rays, axis=1), 1.0)
    uv_back, ok = camera.project(rays * rng.uniform(1, 80, size=(400, 1)))
    assert ok.all()
    # 1e-6 px: the iterative undistortion runs to 1e-12 in normalised coordinates.
    assert np.abs(uv_back - uv).max() < 1e-6


def test_project_matches_plain_pinhole_without_distortion(rng):
    cam = Camera(1280, 1024, K)
    P = rng.uniform([-5, -4, 2], [5, 4, 50], size=(100, 3))
    uv, ok = cam.project(P)
    assert ok.all()
    assert np.allclose(uv, (P @ K.T)[:, :2] / P[:, 2:], atol=1e-9)
    uv, ok = cam.project(np.array([[0.0, 0.0, -1.0]]))
    assert not ok[0] and np.isnan(uv).all()


def test_ray_map_shape_and_centre(camera):
    rays = camera.scaled(0.125).ray_map()
    assert rays.shape == (128, 160, 3) and rays.dtype == np.float32
    assert np.allclose(np.linalg.norm(rays, axis=2), 1.0, atol=1e-6)
    assert (rays[..., 2] > 0).all()


def test_scaled_camera_keeps_pixel_centres():
    cam = Camera(1280, 1024, K)
    half = cam.scaled(0.5)
    assert half.size == (640, 512)
    P = np.array([[1.0, -0.5, 10.0]])
    uv_full, _ = cam.project(P)
    uv_half, _ = half.project(P)
    # Pixel centre convention: u_half = (u_full + 0.5) / 2 - 0.5.
    assert np.allclose(uv_half, (uv_full + 0.5) / 2 - 0.5, atol=1e-12)


def test_undistort_image_moves_a_dot_where_the_model_says():
    cam = Camera(640, 480, [[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]], [-0.3, 0.1, 0.0, 0.0, 0.0])
    ray = np.array([[0.45, 0.3, 1.0]])
    uv_dist, _ = cam.project(ray)
    img = np.zeros((480, 640), np.float32)
    u, v = np.round(uv_dist[0]).astype(int)
    cv2.circle(img, (int(u), int(v)), 4, 1.0, -1)
    out, plain = cam.undistort_image(img)
    uv_plain, _ = plain.project(ray)
    ys, xs = np.nonzero(out > 0.5)
    # The dot is 9 px wide and was drawn at the rounded pixel: 1 px tolerance.
    assert abs(xs.mean() - uv_plain[0, 0]) < 1.0 and abs(ys.mean() - uv_plain[0, 1]) < 1.0
    assert not plain.is_distorted


def test_check_image_size():
    cam = Camera(1280, 1024, K)
    cam.check_image((1024, 1280, 3))
    with pytest.raises(CameraError, match="img.png: image is 1242x375 but the camera file says 1280x1024"):
        cam.check_image((375, 1242, 3), "img.png")


@pytest.mark.parametrize("kwargs, match", [
    (dict(dist=[0.1, 0.2, 0.3]), "4, 5, 8, 12 or 14"),
    (dict(dist=[0.1] * 5, model="fisheye"), "fisheye distortion takes 4"),
    (dict(model="equirect"), "unknown camera model"),
    (dict(K=[[0.0, 0, 1], [0, 1, 1], [0, 0, 1]]), "fx, fy > 0"),
    (dict(width=0), "positive"),
    (dict(K=[[np.nan, 0, 640], [0, 1000, 512], [0, 0, 1]]), r"K must be finite, got \[\[nan"),
    (dict(K=np.eye(4)), r"3x3 matrix, got shape \(4, 4\)"),
])
def test_bad_intrinsics(kwargs, match):
    args = dict(width=1280, height=1024, K=K, dist=[], model="pinhole") | kwargs
    with pytest.raises(CameraError, match=match):
        Camera(**args)


def test_skew_is_applied_both_ways(rng):
    Ks = K.copy()
    Ks[0, 1] = 0.75
    cam = Camera(1280, 1024, Ks, [-0.1, 0.02, 0.0, 0.0, 0.0])
    plain = Camera(1280, 1024, Ks)
    P = rng.uniform([-4, -3, 5], [4, 3, 40], size=(50, 3))
    uv, _ = plain.project(P)
    assert np.allclose(uv, (P @ Ks.T)[:, :2] / P[:, 2:], atol=1e-9)  # full K, skew included
    uv_d, _ = cam.project(P)
    rays = cam.unproject(uv_d)
    assert np.allclose(rays, P / np.linalg.norm(P, axis=1, keepdims=True), atol=1e-9)


def test_fit_image_scales_image_and_camera_together():
    cam = Camera(1920, 1080, np.array([[1500.0, 0, 959.5], [0, 1500.0, 539.5], [0, 0, 1]]), np.zeros(0))
    image = np.zeros((1080, 1920), np.float32)
    same, same_cam = cam.fit_image(image, 1920)
    assert same is image and same_cam is cam  # already fits: nothing resized
    small, small_cam = cam.fit_image(image, 960)
    assert small.shape == (540, 960) and small_cam.size == (960, 540)
    assert small_cam.fx == pytest.approx(750.0) and small_cam.cx == pytest.approx(479.5)


def test_a_distortion_that_folds_inside_the_image_is_refused(tmp_path):
    """k3 = -0.02 turns the radial polynomial back at r = 1.5 (r_d = 0.89) while the corners sit at r_d = 1.06:
    they have no ray, and points from 60 deg off the axis would land on the image. Without k3 it is monotonic."""
    from roadreg.io import read_camera, write_camera

    K = [[520.0, 0, 480.0], [0, 520.0, 270.0], [0, 0, 1]]
    Camera(960, 540, K, [-0.35, 0.12, 0.0005, -0.0003, 0.0]).check_invertible()
    folding = Camera(960, 540, K, [-0.35, 0.12, 0.0005, -0.0003, -0.02])
    with pytest.raises(CameraError, match=r"fold inside the image: the ray found for pixel \(\d+, \d+\) projects"):
        folding.check_invertible()
    write_camera(tmp_path / "cam.json", folding)
    with pytest.raises(CameraError, match="cam.json: the distortion coefficients fold inside the image"):
        read_camera(tmp_path / "cam.json")


def test_a_wide_fisheye_finds_the_rays_of_its_corners():
    """The corner's distorted angle is 1.63 rad; OpenCV's fisheye.undistortPoints clamps it at pi/2 and returns a
    ray that projects 38 px away, which the Newton solve in Camera.unproject does not."""
    fish = Camera(1920, 1080, [[863.59, 0, 621.67], [0, 863.1, 533.97], [0, 0, 1]], [0.1, 0.01, -0.002, 0.0005],
                  "fisheye")
    corner = np.array([[1919.0, 1079.0]])
    assert np.hypot((1919 - 621.67) / 863.59, (1079 - 533.97) / 863.1) > np.pi / 2
    uv, ok = fish.project(fish.unproject(corner) * 7.0)
    assert ok.all() and np.abs(uv - corner).max() < 1e-6
    xy = cv2.fisheye.undistortPoints(corner.reshape(1, 1, 2), fish.K, fish.fisheye4()).reshape(1, 2)
    uv_cv, _ = fish.project(np.array([[xy[0, 0], xy[0, 1], 1.0]]))
    assert np.abs(uv_cv - corner).max() > 10.0
    fish.check_invertible()
