"""The ground scan (roadreg.ground_scan): its Warp kernel against the NumPy twin, and what it tells of views that
fit the photo a tile apart."""
import numpy as np
import pytest

from conftest import warp_devices
from roadreg.camera import Camera
from roadreg.errors import InputError
from roadreg.ground_scan import ground_scan
from roadreg.kernels import reference as ref
from roadreg.pipeline import RegisterOptions, register
from roadreg.render import Renderer, RenderOptions
from roadreg.render.params import camera_params, to_warp_struct
from scenes import TILE_M, ground_texture_scene

DEVICES = warp_devices()


@pytest.mark.parametrize("device", DEVICES)
def test_shift_sums_kernel_matches_twin(device, rng):
    import warp as wp

    from roadreg.kernels.shift_sums import SHIFT_SUM_TERMS, shift_sums

    cam = Camera(200, 150, [[180.0, 0, 99.5], [0, 185.0, 74.5], [0, 0, 1]], [-0.2, 0.05, 0.001, -0.0005, 0.0])
    points = rng.uniform([-4, -3, 4], [4, 3, 9], (3000, 3))
    values = rng.normal(size=3000)
    pixels, _ = cam.project(points)
    offsets = np.vstack([np.zeros(3), rng.uniform(-0.8, 0.8, (40, 3))])
    image = rng.normal(size=(150, 200)).astype(np.float32)
    sums = wp.zeros((len(offsets), SHIFT_SUM_TERMS), dtype=wp.float64, device=device)
    wp.launch(shift_sums, dim=len(offsets),
              inputs=[wp.array(points.astype(np.float32), dtype=wp.vec3, device=device),
                      wp.array(values.astype(np.float32), dtype=float, device=device),
                      wp.array(pixels.astype(np.float32), dtype=wp.vec2, device=device),
                      wp.array(offsets.astype(np.float32), dtype=wp.vec3, device=device),
                      to_warp_struct(camera_params(cam)), wp.array(image, dtype=float, device=device)],
              outputs=[sums], device=device)
    got = sums.numpy()
    want = ref.shift_sums(points.astype(np.float32), values.astype(np.float32), pixels, offsets.astype(np.float32),
                          camera_params(cam), image)
    # float32 projections: a sample within ~1e-4 px of the border may fall either side
    assert np.abs(got[:, 0] - want[:, 0]).max() <= 2
    assert want[:, 0].min() > 1000
    same = got[:, 0] == want[:, 0]
    assert same.sum() >= len(offsets) - 3
    # sums of ~2000 float32 products against float64
    np.testing.assert_allclose(got[same, 1:6], want[same, 1:6], rtol=1e-4, atol=1e-2)
    # the mean displacement: 0 at the zero offset (float32 rounding), then the twin's to 1e-3 px
    np.testing.assert_allclose(got[same, 6] / got[same, 0], want[same, 6] / want[same, 0], atol=1e-3)
    assert got[0, 6] / got[0, 0] < 1e-3


@pytest.fixture(scope="module")
def tiles():
    cloud, camera, pose = ground_texture_scene("tiles")
    renderer = Renderer(cloud, device="cpu")
    return renderer, camera, pose, renderer.render(camera, pose, RenderOptions())


@pytest.fixture(scope="module")
def noise():
    cloud, camera, pose = ground_texture_scene("noise")
    renderer = Renderer(cloud, device="cpu")
    return renderer, camera, pose, renderer.render(camera, pose, RenderOptions())


def test_tiles_fit_the_photo_as_well_a_tile_apart(tiles):
    _, _, _, view = tiles
    scan = ground_scan(view, view.gray, np.array([0.0, 0.0, 1.0]))
    assert scan.score > 0.9
    assert scan.gap < 0.02
    moved = np.abs(scan.rival_offset_world[:2])
    # a whole number of tiles along x or y (the grid's finest step here is about 1 cm)
    assert np.min(np.abs(moved - TILE_M * np.round(moved / TILE_M))) < 0.02
    assert TILE_M - 0.02 < moved.max() < 3.0 + 0.02
    assert scan.rival_px >= 24


def test_noise_has_one_fit(noise):
    _, _, _, view = noise
    scan = ground_scan(view, view.gray, np.array([0.0, 0.0, 1.0]))
    assert scan.score > 0.9
    # the best separate fit of a 15 cm value noise scores far lower
    assert scan.gap > 0.3


def test_register_refuses_a_pose_the_ground_scan_finds_ambiguous(tiles, noise):
    renderer, camera, pose, view = tiles
    reg = register(renderer, camera, view.gray, None, init_pose=pose)
    assert not reg.success
    assert "not the only fit along the ground" in reg.reason
    assert reg.ground_gap < 0.02 and reg.pose is None
    kept = register(renderer, camera, view.gray, None, RegisterOptions(min_ground_gap=None), init_pose=pose)
    assert kept.success and kept.ground_gap is None
    assert kept.pose.rotation_error_deg(pose) < 0.05 and kept.pose.centre_error_m(pose) < 0.02
    renderer, camera, pose, view = noise
    reg = register(renderer, camera, view.gray, None, init_pose=pose)
    assert reg.success, reg.reason
    assert reg.quality()["ground_gap"] > 0.3
    assert reg.pose.rotation_error_deg(pose) < 0.05 and reg.pose.centre_error_m(pose) < 0.02


@pytest.mark.parametrize("bad", [{"min_ground_gap": float("nan")}, {"ground_scan_m": 0.0},
                                 {"ground_scan_m": float("inf")}])
def test_bad_ground_scan_options(bad):
    with pytest.raises(InputError, match="ground"):
        RegisterOptions(**bad)
