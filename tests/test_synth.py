"""Synthetic scenes: ground truth against the photo, determinism, the survey's character, the modality gap."""
import json

import cv2
import numpy as np
import pytest
from conftest import warp_devices

from roadreg.errors import InputError
from roadreg.io import read_camera, read_cloud, read_pose
from roadreg.io.images import read_image, to_gray_float
from roadreg.pose import Pose
from roadreg.render import Renderer
from roadreg.similarity import local_ncc
from roadreg.synth import PRESETS, SynthOptions, generate_scene, make_scene
from roadreg.synth.objects import CONE_ORANGE

SMALL = SynthOptions(width=640, height=360, points=400_000)
TEXTURED = [p for p in PRESETS if p != "low-texture"]


@pytest.fixture(scope="module")
def scenes():
    return {p: generate_scene(p, 1, SMALL) for p in PRESETS}


@pytest.mark.parametrize("device", warp_devices())
def test_first_hit_kernel_matches_twin(device, rng):
    import warp as wp
    from roadreg.kernels import reference as ref
    from roadreg.kernels.raycast import first_hit

    verts = rng.uniform(-5, 5, (60, 3))
    faces = rng.integers(0, 60, (40, 3))
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    origins = rng.uniform(-1, 1, (3000, 3)) + [0, 0, 12]
    dirs = rng.normal(size=(3000, 3)) * [0.3, 0.3, 1] - [0, 0, 2]
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    mesh = wp.Mesh(points=wp.array(verts.astype(np.float32), dtype=wp.vec3, device=device),
                   indices=wp.array(faces.astype(np.int32).ravel(), dtype=wp.int32, device=device))
    t = wp.empty(3000, dtype=float, device=device)
    f = wp.empty(3000, dtype=wp.int32, device=device)
    b = wp.empty(3000, dtype=wp.vec2, device=device)
    wp.launch(kernel=first_hit, dim=3000, inputs=[mesh.id, wp.array(origins.astype(np.float32), dtype=wp.vec3, device=device),
                                                  wp.array(dirs.astype(np.float32), dtype=wp.vec3, device=device), 100.0],
              outputs=[t, f, b], device=device)
    t_r, f_r, b_r = ref.first_hit(verts.astype(np.float32), faces, origins.astype(np.float32), dirs.astype(np.float32), 100.0)
    t_k, f_k, b_k = t.numpy(), f.numpy(), b.numpy()
    assert (f_r >= 0).sum() > 300
    # float32 kernel vs float64 twin on the same float32 inputs: 1e-4 m at ~20 m range; rays grazing an
    # edge may pick the neighbouring face, so compare faces where both agree something was hit.
    assert np.mean(f_k == f_r) > 0.995
    same = (f_k == f_r) & (f_r >= 0)
    assert np.abs(t_k[same] - t_r[same]).max() < 1e-4
    assert np.abs(b_k[same] - b_r[same]).max() < 1e-4


def _cone_silhouette(world: np.ndarray, pose: Pose, camera, height=0.7, radius=0.17) -> np.ndarray:
    """(H, W) bool: pixels covered by the front side of a cone standing at `world`, by OpenCV projection."""
    a, h = np.meshgrid(np.linspace(0, 2 * np.pi, 720, endpoint=False), np.linspace(0, height, 240))
    r = radius * (1 - h / height)
    pts = np.stack([world[0] + r * np.cos(a), world[1] + r * np.sin(a), world[2] + h], -1).reshape(-1, 3)
    normal = np.stack([np.cos(a), np.sin(a), np.full_like(a, radius / height)], -1).reshape(-1, 3)
    front = np.einsum("ij,ij->i", normal, pose.centre_world - pts) > 0
    rvec, tvec = pose.to_rvec_tvec()
    uv, _ = cv2.projectPoints(pts[front], rvec, tvec, camera.K, camera.dist)
    ij = np.round(uv.reshape(-1, 2)).astype(int)
    mask = np.zeros((camera.height, camera.width), np.uint8)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < camera.width) & (ij[:, 1] >= 0) & (ij[:, 1] < camera.height)
    mask[ij[ok, 1], ij[ok, 0]] = 1
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0


def test_scene_folder_ground_truth_puts_cones_on_their_pixels(tmp_path):
    paths = make_scene("straight-road", 4, tmp_path / "s", SynthOptions(width=1280, height=720, points=200_000))
    camera = read_camera(paths["camera.json"])
    pose = read_pose(paths["gt.json"])
    meta = json.loads(paths["scene.json"].read_text())
    image = read_image(paths["image.png"])
    assert image.shape == (720, 1280, 3) and camera.is_distorted
    assert len(meta["cones"]) >= 4
    b, g, r = (image[..., k].astype(np.float64) for k in range(3))
    orange = (r > 60) & (r > 1.3 * g) & (g > 1.6 * b)  # cone orange, lit or in shade; not brown pavers or bark
    offsets = []
    for cone in meta["cones"]:
        world = np.asarray(cone["world"])
        rvec, tvec = pose.to_rvec_tvec()
        uv, _ = cv2.projectPoints(world[None], rvec, tvec, camera.K, camera.dist)
        assert np.allclose(uv.ravel(), cone["pixel"], atol=1e-6)  # scene.json agrees with gt.json + camera.json
        silhouette = _cone_silhouette(world, pose, camera)
        near = cv2.dilate(silhouette.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        around = cv2.dilate(silhouette.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        blob = orange & around
        # the orange pixels around the cone are its silhouette to within a pixel, and cover most of it
        assert (blob & near).sum() >= 0.95 * blob.sum()
        assert (blob & silhouette).sum() >= 0.6 * silhouette.sum()
        ys, xs = np.nonzero(silhouette)
        yb, xb = np.nonzero(blob)
        offsets.append(np.hypot(xs.mean() - xb.mean(), ys.mean() - yb.mean()))
    assert np.median(offsets) < 1.0


def test_same_seed_same_bytes_other_seed_other_scene(tmp_path):
    opts = SynthOptions(width=320, height=180, points=50_000)
    a = make_scene("intersection", 7, tmp_path / "a", opts)
    b = make_scene("intersection", 7, tmp_path / "b", opts)
    c = make_scene("intersection", 8, tmp_path / "c", opts)
    for name in a:
        assert a[name].read_bytes() == b[name].read_bytes(), name
    assert a["image.png"].read_bytes() != c["image.png"].read_bytes()
    ca, cc = read_cloud(a["cloud.laz"]), read_cloud(c["cloud.laz"])
    assert len(ca) == len(cc) == 50_000
    assert not np.allclose(ca.xyz_local[:1000] + ca.origin, cc.xyz_local[:1000] + cc.origin, atol=1.0)


@pytest.mark.parametrize("preset", list(PRESETS))
def test_camera_is_pole_mounted(scenes, preset):
    s = scenes[preset]
    _, pitch, roll = s.pose.heading()
    height = s.pose.centre_world[2] - s.origin_world[2]
    assert 4.0 <= height <= 12.0 and 5.0 <= pitch <= 30.0 and abs(roll) <= 1.0
    offset = s.rough_position_world - s.pose.centre_world
    assert np.all(np.abs(offset[:2]) <= 2.0) and abs(offset[2]) <= 0.5


def test_survey_is_dense_on_ground_sparse_on_walls_and_empty_under_canopies(scenes):
    s = scenes["straight-road"]
    xyz = s.cloud.xyz_local.astype(np.float64)
    from roadreg.synth.presets import plan_scene

    layout = plan_scene("straight-road", 1, SMALL.half_extent, SMALL.ground_res)
    # ground: the open road, points per m^2
    road = (np.abs(xyz[:, 1]) < 3.0) & (np.abs(xyz[:, 0]) < 30.0) & (xyz[:, 2] < 0.1)
    ground_density = road.sum() / (6.0 * 60.0)
    # walls: the street-facing facades (a 0.1 m slab in front of each), per m^2
    wall_pts, wall_area = 0, 0.0
    for b in layout.buildings:
        face_y = b.centre[1] - np.sign(b.centre[1]) * 0.5 * b.size[1]
        sel = (np.abs(xyz[:, 0] - b.centre[0]) < 0.5 * b.size[0] - 0.5) & (np.abs(xyz[:, 1] - face_y) < 0.1) & \
              (xyz[:, 2] > 1.0) & (xyz[:, 2] < b.height - 0.5)
        wall_pts += sel.sum()
        wall_area += (b.size[0] - 1.0) * (b.height - 1.5)
    assert ground_density > 20.0
    assert 0.0 < wall_pts / wall_area < 0.5 * ground_density
    under, area = 0, 0.0
    for t in layout.trees:
        r = np.hypot(xyz[:, 0] - t.xy[0], xyz[:, 1] - t.xy[1])
        under += ((r > 0.4) & (r < 0.5 * t.canopy_radius) & (xyz[:, 2] < t.trunk_height - 0.5)).sum()
        area += np.pi * ((0.5 * t.canopy_radius) ** 2 - 0.4**2)
    # beneath the leaves only the most oblique pulses reach the ground (measured 14 % of open ground)
    assert under / area < 0.25 * ground_density
    # range noise: 1-3 cm along near-vertical rays shows up as the flat road's z spread
    assert 0.008 < np.std(xyz[road, 2]) < 0.035


def test_paint_is_brighter_than_asphalt_in_intensity(scenes):
    s = scenes["intersection"]
    xyz, inten = s.cloud.xyz_local, s.cloud.intensity
    from roadreg.synth.presets import plan_scene

    ground = plan_scene("intersection", 1, SMALL.half_extent, SMALL.ground_res).painter.map
    on_road = xyz[:, 2] < 0.1
    _, refl = ground.sample(xyz[on_road, :2].astype(np.float64))
    paint, asphalt = inten[on_road][refl > 0.7], inten[on_road][refl < 0.2]
    assert paint.size > 1000 and asphalt.size > 10000
    assert np.median(paint) > 4.0 * np.median(asphalt)
    assert s.cloud.rgb is not None and s.cloud.rgb.std() > 10


@pytest.mark.parametrize("preset", TEXTURED)
def test_render_at_truth_beats_offset_poses_but_is_no_copy(scenes, preset):
    s = scenes[preset]
    renderer = Renderer(s.cloud, device="cpu")
    photo = to_gray_float(s.image_bgr)

    def score(pose: Pose) -> float:
        r = renderer.render(s.camera, pose)
        return local_ncc(r.gray, photo, r.valid)

    truth = score(s.pose)
    rng = np.random.default_rng(3)
    offsets = []
    for k in range(3):
        axis = rng.normal(size=3)
        offsets.append(score(s.pose.perturbed(np.r_[0, 0, 0, np.radians(1.0) * axis / np.linalg.norm(axis)])))
        # 0.5 m across the view; along the optical axis it barely shows on content 20-40 m away
        a = 2 * np.pi * k / 3
        T = s.pose.T_world_from_cam.copy()
        T[:3, 3] += 0.5 * (np.cos(a) * T[:3, 0] + np.sin(a) * T[:3, 1])
        offsets.append(score(Pose(np.linalg.inv(T))))
    assert truth > 1.15 * max(offsets)  # measured 1.2-2.2 on these scenes
    assert truth < 0.8  # a copy of the photo scores 1: the modality gap is real
    assert local_ncc(photo, photo, np.ones_like(photo, bool)) > 0.999


def test_low_texture_scene_is_bare(scenes):
    s = scenes["low-texture"]
    assert s.cloud.intensity.std() / s.cloud.intensity.mean() < 0.2
    gray = to_gray_float(s.image_bgr)
    lap = cv2.Laplacian(cv2.GaussianBlur(gray, (0, 0), 2.0), cv2.CV_32F)
    textured = to_gray_float(scenes["intersection"].image_bgr)
    lap_t = cv2.Laplacian(cv2.GaussianBlur(textured, (0, 0), 2.0), cv2.CV_32F)
    assert np.abs(lap).mean() < 0.3 * np.abs(lap_t).mean()


def test_cone_material_is_the_orange_the_test_looks_for():
    r, g, b = CONE_ORANGE.rgb
    assert r > 3 * g > 3 * b


@pytest.mark.parametrize("kwargs, message", [
    ({"width": 4000}, "photo size"), ({"half_extent": 5.0}, "half extent"), ({"cones": -1}, "cone count"),
])
def test_bad_options_are_named(kwargs, message):
    with pytest.raises(InputError, match=message):
        SynthOptions(**kwargs)


def test_unknown_preset_is_named():
    with pytest.raises(InputError, match="unknown preset 'highway'.*intersection"):
        generate_scene("highway", 0, SMALL)
