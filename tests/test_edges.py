"""Geometric edges of a rendered view: occluding edges on their foreground side, creases of the normal map."""
import numpy as np
import pytest
from scenes import box_on_ground_cloud, distance_to_box_outline

from roadreg.camera import Camera
from roadreg.edges.lift import crease_edges, depth_edges, fitted_normals, sample_edges, view_edges
from roadreg.pose import Pose
from roadreg.render import Renderer

ORIGIN = np.array([500000.0, 4000000.0, 100.0])


def test_depth_edges_mark_the_near_side_of_a_jump_and_not_a_steady_slope_or_a_hole():
    h, w = 60, 80
    rows = np.arange(h, dtype=np.float32)[:, None]
    depth = np.repeat(40.0 - 0.6 * rows, w, axis=1)  # ground far up the image: 0.6 m a row, twice min_step
    valid = np.ones((h, w), bool)
    depth[20:30, 30:40] = 5.0  # a near object in front of it
    valid[45:50, 10:15] = False  # a hole of a sparse view
    edges = depth_edges(depth, valid)
    outline = np.zeros((h, w), bool)
    outline[20:30, 30:40] = True
    outline[21:29, 31:39] = False  # the object's outermost pixels: the near side of each jump
    assert np.array_equal(edges, outline)
    # a jump under max(0.3 m, 5 % of depth) is no edge: the object 0.8 m in front of the ground, 21-27 m away
    depth[20:30, 30:40] = 39.2 - 0.6 * rows[20:30]
    assert not depth_edges(depth, valid).any()


def test_creases_where_two_smooth_planes_meet_not_on_a_rough_surface_or_across_a_jump(rng):
    h, w = 40, 60
    normal = np.zeros((h, w, 3), np.float32)
    normal[:, :30] = (0.0, 0.0, -1.0)  # facing the camera
    normal[:, 30:] = (np.sin(np.radians(45)), 0.0, -np.cos(np.radians(45)))  # turned 45 deg
    rough = rng.normal(size=(10, 60, 3))
    normal[30:] = (rough / np.linalg.norm(rough, axis=2, keepdims=True)).astype(np.float32)
    depth = np.full((h, w), 10.0, np.float32)
    valid = np.ones((h, w), bool)
    creases = crease_edges(normal, valid, depth)
    assert set(np.nonzero(creases)[1]) == {29}  # the last pixel before the turn
    assert creases[2:30, 29].all() and not creases[30:].any()
    depth[:, 30:] = 14.0  # the same turn across a 4 m jump: an occluding edge, not a crease
    assert not crease_edges(normal, valid, depth).any()


@pytest.fixture(scope="module")
def box_view():
    cloud = box_on_ground_cloud(np.random.default_rng(0), ORIGIN)
    camera = Camera(320, 240, np.array([[400.0, 0.0, 159.5], [0.0, 400.0, 119.5], [0.0, 0.0, 1.0]]), np.zeros(5))
    return Renderer(cloud, device="cpu").render(camera, Pose.from_heading(ORIGIN + [0.0, 0.0, 3.0], 0.0, 12.0))


def test_rendered_occluding_edges_lie_on_the_box_outline(box_view):
    edges = depth_edges(box_view.depth, box_view.valid)
    d = distance_to_box_outline(box_view.xyz_world[edges] - ORIGIN)
    # the box's two sides and its top back edge, about 260 px long, against the ground behind;
    # the ground itself (2-20 m at up to 0.9 m a row) and its holes give none
    assert (d < 0.15).sum() > 150
    assert np.mean(d < 0.15) > 0.9


def test_rendered_creases_lie_on_the_box_outline(box_view):
    fitted = fitted_normals(box_view)
    # far up the image the ground's windows hold one row of points: no plane, a normal facing the camera
    assert 0.1 < 1.0 - fitted.sum() / box_view.valid.sum() < 0.5
    creases = crease_edges(box_view.normal_cam, fitted, box_view.depth)
    d = distance_to_box_outline(box_view.xyz_world[creases] - ORIGIN)
    # the box's front top edge (about 100 px): with the unfitted normals 93 % of the creases lay elsewhere, on
    # the line where the ground's normals stop being fitted
    assert (d < 0.15).sum() > 30
    assert np.mean(d < 0.15) > 0.9


def test_view_edges_of_a_cloud_of_one_intensity_come_from_geometry_only(box_view):
    appearance, _ = view_edges(box_view, geometric=False)
    geometric, _ = view_edges(box_view, geometric=True)
    assert appearance.sum() == 0
    expected = depth_edges(box_view.depth, box_view.valid)
    expected |= crease_edges(box_view.normal_cam, fitted_normals(box_view), box_view.depth)
    assert np.array_equal(geometric, expected) and geometric.sum() > 150
    xyz, uv = sample_edges(box_view, geometric, max_samples=50, seed=0)  # at most one per 3 x 3 cell, then 50
    assert len(xyz) == 50 and np.all(geometric[uv[:, 1].astype(int), uv[:, 0].astype(int)])
    assert np.allclose(xyz, box_view.xyz_world[uv[:, 1].astype(int), uv[:, 0].astype(int)])
