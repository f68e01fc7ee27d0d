"""Every real case loads, and its points land inside its image in the thousands at the true pose."""
import numpy as np
import pytest

from conftest import realdata_cases
from roadreg.camera import Camera
from roadreg.io import read_cloud, read_image
from roadreg.pose import Pose

CASES = realdata_cases()


@pytest.fixture(scope="module")
def clouds(realdata):
    cache = {}

    def get(rel):
        if rel not in cache:
            cache[rel] = read_cloud(realdata / rel)
        return cache[rel]

    return get


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_case_projects_into_its_image(realdata, clouds, case):
    cloud = clouds(case["cloud"])
    image = read_image(realdata / case["image"])
    camera = Camera(case["width"], case["height"], np.array(case["K"]), np.array(case["dist"]))
    camera.check_image(image.shape, case["image"])
    pose = Pose(np.array(case["T_cam_from_world"]))
    assert np.allclose(pose.centre_world, case["camera_centre"], atol=1e-3)
    uv, front = camera.project((cloud.xyz_world - 0) @ pose.R.T + pose.t)
    inside = front & (uv[:, 0] >= -0.5) & (uv[:, 0] < camera.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < camera.height - 0.5)
    # The sparsest case (a 32-beam nuScenes sweep, one of six cameras) still puts ~3,000 points in view.
    assert inside.sum() >= 2000
    if case["appearance"] == "intensity":
        assert cloud.intensity is not None and np.ptp(cloud.intensity) > 0
