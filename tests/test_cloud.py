import numpy as np
import pytest

from roadreg.cloud import PointCloud
from roadreg.errors import InputError

UTM = np.array([692571.93, 5339110.80, 412.37])


def test_utm_coordinates_keep_a_millimetre(rng):
    xyz = UTM + rng.uniform(-300, 300, size=(1000, 3))
    cloud = PointCloud.from_world(xyz)
    assert cloud.xyz_local.dtype == np.float32
    assert np.abs(cloud.xyz_world - xyz).max() < 1e-4  # float32 ulp at 300 m is 3e-5 m


def test_crop_radius_3d_and_horizontal(rng):
    xyz = UTM + rng.uniform(-50, 50, size=(5000, 3))
    cloud = PointCloud.from_world(xyz, intensity=np.arange(5000, dtype=np.float32))
    crop = cloud.crop_radius(UTM, 20.0)
    d = np.linalg.norm(xyz - UTM, axis=1)
    assert len(crop) == int((d <= 20.0).sum()) > 0
    assert np.array_equal(crop.intensity, np.flatnonzero(d <= 20.0).astype(np.float32))
    flat = cloud.crop_radius(UTM, 20.0, horizontal=True)
    assert len(flat) == int((np.linalg.norm((xyz - UTM)[:, :2], axis=1) <= 20.0).sum())


def test_voxel_downsample_centroids_and_colours():
    xyz = np.array([[0.01, 0.01, 0.01], [0.03, 0.03, 0.03], [0.51, 0.0, 0.0], [0.53, 0.0, 0.0]]) + UTM
    rgb = np.array([[0, 0, 0], [100, 200, 50], [10, 10, 10], [30, 30, 30]], np.uint8)
    cloud = PointCloud.from_world(xyz, rgb=rgb, origin=UTM)  # voxel edges fall on multiples of 0.1 m from UTM
    down = cloud.voxel_downsample(0.1)
    assert len(down) == 2
    order = np.argsort(down.xyz_local[:, 0])
    assert np.allclose(down.xyz_world[order], [xyz[:2].mean(0), xyz[2:].mean(0)], atol=1e-4)
    assert np.array_equal(down.rgb[order], [[50, 100, 25], [20, 20, 20]])


def test_statistics_density(rng):
    # 10 x 10 m fully covered at 4 points per m^2 cell.
    g = np.stack(np.meshgrid(np.arange(0, 10, 0.5) + 0.25, np.arange(0, 10, 0.5) + 0.25), -1).reshape(-1, 2)
    xyz = np.concatenate([g, np.zeros((g.shape[0], 1))], 1) + UTM
    s = PointCloud.from_world(xyz).statistics()
    assert s["points"] == 400 and s["occupied_area_m2"] == 100.0 and s["density_per_m2"] == 4.0
    assert s["fields"] == ["x", "y", "z"]


def test_mismatched_attribute_lengths():
    with pytest.raises(InputError, match="rgb has 2 rows for 3 points"):
        PointCloud(np.zeros(3), np.zeros((3, 3)), rgb=np.zeros((2, 3)))
