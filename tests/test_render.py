"""Neighbor rendering on scenes with exact answers: holes, bleeding, distortion, determinism, real photos."""
import cv2
import numpy as np
import pytest

from conftest import realdata_cases, warp_devices
from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.errors import InputError
from roadreg.pose import Pose, so3_exp
from roadreg.render import RenderOptions, Renderer
from scenes import facing_pose, plane_cloud, small_camera

ORIGIN = np.array([500000.0, 4000000.0, 100.0])


def exact_plane_hits(camera: Camera, pose: Pose, plane_x: float) -> np.ndarray:
    """World points where each pixel's ray meets the plane x = plane_x."""
    rays_world = camera.ray_map().astype(np.float64) @ pose.R  # R^T ray, row-wise
    s = (plane_x - pose.centre_world[0]) / rays_world[..., 0]
    return pose.centre_world + rays_world * s[..., None]


@pytest.mark.parametrize("device", warp_devices())
def test_sparse_plane_is_filled_and_exact(device, rng):
    cam = small_camera()  # 96 x 72, f = 80: a pixel covers 12.5 cm at 10 m
    cloud = plane_cloud(rng, 10.0, 8.0, 0.3, cell=2.0)  # one point per ~6 pixels; 16 px checker cells
    pose = facing_pose()
    renderer = Renderer(cloud, device=device)
    direct = renderer.render(cam, pose, RenderOptions(mode="direct"))
    assert direct.valid.mean() < 0.25  # direct projection leaves most pixels empty
    # Windows of ~9 points make every plane fit well posed (the default of 4 favours sharp, matchable views).
    view = renderer.render(cam, pose, RenderOptions(xi=0.2, target_neighbours=9.0, max_radius=8))
    assert view.valid.mean() > 0.98
    err = np.linalg.norm(view.xyz_world - exact_plane_hits(cam, pose, ORIGIN[0] + 10.0), axis=-1)
    assert np.nanmax(err[view.valid]) < 1e-3  # every pixel's 3D point within 1 mm of the exact hit
    assert np.allclose(view.depth[view.valid], (view.xyz_world[view.valid] - pose.centre_world) @ pose.R[2], atol=1e-3)
    assert np.allclose(view.normal_cam[view.valid], [0, 0, -1], atol=1e-3)  # facing the camera
    # The checker texture survives: gray takes both checker values.
    assert np.percentile(view.gray[view.valid], 10) < 0.3 and np.percentile(view.gray[view.valid], 90) > 0.7


@pytest.mark.parametrize("mode", ["neighbor", "direct"])
def test_empty_pixels_and_types_are_those_documented(rng, mode):
    cloud = plane_cloud(rng, 10.0, 4.0, 0.3, cell=2.0)  # 8 m wide, the view 12 m: its sides stay empty
    view = Renderer(cloud, device="cpu").render(small_camera(), facing_pose(), RenderOptions(mode=mode))
    empty = ~view.valid
    assert 0.1 < empty.mean() < 0.9
    assert (view.gray.dtype, view.depth.dtype, view.xyz_world.dtype, view.normal_cam.dtype, view.source_index.dtype) \
        == (np.float32, np.float32, np.float64, np.float32, np.int64)
    assert np.all(view.gray[empty] == 0.0) and np.all(view.source_index[empty] == -1)
    assert np.isnan(view.depth[empty]).all() and np.isnan(view.xyz_world[empty]).all()
    assert np.isnan(view.normal_cam[empty]).all()
    assert np.isfinite(view.xyz_world[view.valid]).all() and (view.source_index[view.valid] >= 0).all()
    # a direct pixel shows its own point, to float32 precision about the cloud's origin
    if mode == "direct":
        np.testing.assert_allclose(view.xyz_world[view.valid], cloud.xyz_world[view.source_index[view.valid]], atol=1e-5)


def two_walls(rng):
    near = plane_cloud(rng, 4.0, 1.0, 0.12, origin=ORIGIN)  # sparse: ~1 point per 5 pixels at 4 m
    far = plane_cloud(rng, 12.0, 12.0, 0.05, origin=ORIGIN)  # dense: several points per pixel at 12 m
    xyz = np.concatenate([near.xyz_world, far.xyz_world])
    return PointCloud.from_world(xyz, rgb=np.concatenate([near.rgb, far.rgb]))


@pytest.mark.parametrize("device", warp_devices())
def test_background_does_not_bleed_through(device, rng):
    cam = small_camera()
    pose = facing_pose()
    renderer = Renderer(two_walls(rng), device=device)
    # Pixels whose rays hit the near wall (|y|, |z| < 1 m at 4 m), 3 px inside its border.
    hits = exact_plane_hits(cam, pose, ORIGIN[0] + 4.0) - ORIGIN
    inside = (np.abs(hits[..., 1]) < 1.0 - 3 * 0.05) & (np.abs(hits[..., 2]) < 1.0 - 3 * 0.05)
    assert inside.sum() > 600
    direct = renderer.render(cam, pose, RenderOptions(mode="direct"))
    bleed_direct = np.mean(direct.depth[inside] > 8.0)
    view = renderer.render(cam, pose, RenderOptions(xi=0.3))
    bleed = np.mean(~view.valid[inside] | (view.depth[inside] > 8.0))
    assert bleed_direct > 0.5  # the far wall shows through most of the near one
    assert bleed < 0.01, f"neighbor rendering lets {bleed:.1%} of the far wall through"


@pytest.mark.parametrize("device", warp_devices())
def test_distorted_render_matches_remapped_undistorted_render(device, rng):
    K = np.array([[100.0, 0, 79.5], [0, 100.0, 59.5], [0, 0, 1]])
    distorted = Camera(160, 120, K, [-0.25, 0.06, 0.001, -0.0005, 0.0])
    plain = distorted.without_distortion()
    # 1.5 m checker cells (25 px): the distorted view's windows cover up to ~25 % more or less of the
    # plane than the plain view's, which only matters near checker edges.
    cloud = plane_cloud(rng, 6.0, 8.0, 0.03, cell=1.5)
    pose = facing_pose()
    renderer = Renderer(cloud, device=device)
    opts = RenderOptions(radius=2, xi=0.2)
    view_d = renderer.render(distorted, pose, opts)
    view_p = renderer.render(plain, pose, opts)
    # For each distorted pixel, where its ray lands in the undistorted image.
    uv, _ = plain.project(distorted.ray_map().reshape(-1, 3).astype(np.float64))
    map_xy = uv.reshape(120, 160, 2).astype(np.float32)
    remapped = cv2.remap(view_p.gray, map_xy[..., 0], map_xy[..., 1], cv2.INTER_LINEAR)
    inside = (map_xy[..., 0] > 2) & (map_xy[..., 0] < 157) & (map_xy[..., 1] > 2) & (map_xy[..., 1] < 117) & view_d.valid
    diff = np.abs(remapped - view_d.gray)[inside]
    # Checker edges resampled by bilinear remap differ by up to a pixel; the bulk agrees closely.
    assert np.median(diff) < 0.02 and np.mean(diff) < 0.06
    assert np.corrcoef(remapped[inside], view_d.gray[inside])[0, 1] > 0.9
    # The 3D points agree exactly: both are ray-plane hits of the same plane.
    err = np.linalg.norm(view_d.xyz_world - exact_plane_hits(distorted, pose, ORIGIN[0] + 6.0), axis=-1)
    assert np.nanmax(err[view_d.valid]) < 1e-3


def test_render_is_deterministic_and_render_many_matches(rng):
    cam = small_camera()
    renderer = Renderer(two_walls(rng), device="cpu")
    poses = [Pose.from_heading(ORIGIN, yaw, 2.0) for yaw in (-3.0, 0.0, 3.0)]
    a = renderer.render(cam, poses[1])
    b = renderer.render(cam, poses[1])
    for key, value in a.as_npz_dict().items():
        assert np.array_equal(value, b.as_npz_dict()[key], equal_nan=True), key
    alone = [renderer.render(cam, pose) for pose in poses * 2]
    for in_flight in (1, 2, 3):  # in order, and each view as rendered alone
        many = list(renderer.render_many(cam, poses * 2, in_flight=in_flight))
        assert [v.pose for v in many] == poses * 2
        for view, ref in zip(many, alone):
            assert np.array_equal(view.gray, ref.gray) and np.array_equal(view.xyz_world, ref.xyz_world, equal_nan=True)
    assert np.array_equal(many[1].gray, a.gray)
    assert not np.array_equal(many[0].gray, many[2].gray)
    with pytest.raises(InputError, match="in_flight"):
        list(renderer.render_many(cam, poses, in_flight=0))


@pytest.mark.parametrize("device", warp_devices())
def test_renders_in_several_threads_match_one_at_a_time(device, rng):
    """Threads rendering at once (own device images, shared cloud) give the sequential renders, also with
    two value appearances of one cloud in flight."""
    from concurrent.futures import ThreadPoolExecutor

    cam = small_camera()
    base = plane_cloud(rng, 10.0, 8.0, 0.3)
    cloud = PointCloud.from_world(base.xyz_world, rgb=base.rgb, intensity=rng.uniform(0, 1000, len(base)))
    jobs = [(Pose.from_heading(np.asarray(ORIGIN), yaw, 0.0), RenderOptions(appearance=app))
            for yaw in (-4.0, 0.0, 4.0) for app in ("rgb", "intensity", "headlight")]
    alone = [Renderer(cloud, device=device).render(cam, pose, opts) for pose, opts in jobs]
    renderer = Renderer(cloud, device=device)
    with ThreadPoolExecutor(max_workers=4) as pool:
        together = list(pool.map(lambda job: renderer.render(cam, *job), jobs * 3))
    for i, view in enumerate(together):
        assert np.array_equal(view.gray, alone[i % len(jobs)].gray), i
        assert np.array_equal(view.xyz_world, alone[i % len(jobs)].xyz_world, equal_nan=True), i
    assert not np.array_equal(alone[0].gray, alone[1].gray)  # rgb and intensity differ


@pytest.mark.parametrize("radius", [None, 2])
def test_cpu_row_bands_match_one_launch(rng, radius):
    """On the CPU the per-pixel kernels run in row bands on several threads, and the z-buffer in ranges of points
    merged after: the same keys and view to the bit as one launch each, with bands of unequal height (5 threads x 4
    bands over 72 rows: 3 or 4 rows), windows crossing them, and 4 ranges of points (ZBUFFER_RANGES) competing for
    pixels."""
    cam = small_camera()
    cloud = two_walls(rng)
    pose = Pose.from_heading(ORIGIN, 20.0, 10.0)  # past the far wall's side: empty pixels too
    opts = RenderOptions(radius=radius)
    single, threaded = Renderer(cloud, device="cpu", cpu_threads=1), Renderer(cloud, device="cpu", cpu_threads=5)
    one, banded = single.render(cam, pose, opts), threaded.render(cam, pose, opts)
    assert 0.3 < one.valid.mean() < 0.95 and np.nanmax(one.depth) - np.nanmin(one.depth) > 6.0  # both walls
    for key, value in one.as_npz_dict().items():
        assert np.array_equal(value, banded.as_npz_dict()[key], equal_nan=True), key
    keys = [r.render_device(cam, pose, opts)[0].keys.numpy() for r in (single, threaded)]
    assert np.array_equal(keys[0], keys[1])
    with pytest.raises(InputError, match="cpu_threads must be at least 1"):
        Renderer(cloud, device="cpu", cpu_threads=0)


def test_reduced_scale_and_options(rng):
    cam = small_camera()
    renderer = Renderer(plane_cloud(rng, 10.0, 8.0, 0.3), device="cpu")
    quarter = renderer.render(cam, facing_pose(), RenderOptions(scale=0.5))
    assert quarter.gray.shape == (36, 48) and quarter.camera.size == (48, 36)
    assert quarter.valid.mean() > 0.98
    with pytest.raises(InputError, match="unknown render mode"):
        RenderOptions(mode="splat")
    with pytest.raises(InputError, match="has no intensity"):
        renderer.render(cam, facing_pose(), RenderOptions(appearance="intensity"))


@pytest.mark.parametrize("options, message", [
    ({"radius": 33}, "neighbour radius must be 0..32 px, got 33"),
    ({"radius": -1}, "neighbour radius must be 0..32 px"),
    ({"min_radius": 5, "max_radius": 3}, "need 1 <= min_radius <= max_radius <= 32, got 5, 3"),
    ({"xi": 0.0}, "foreground threshold xi must be positive"),
    ({"foreground": "nearest"}, "unknown foreground 'nearest'"),
    ({"xi_rel": 1.5}, r"xi_rel must be in \[0, 1\], got 1.5"),
    ({"near": 5.0, "far": 2.0}, "need 0 < near < far <= 400000 m, got near 5.0, far 2.0"),
    ({"far": 5e5}, "need 0 < near < far <= 400000 m"),
    ({"weights": "gaussian"}, "unknown shading weights 'gaussian'"),
    ({"idw_px": 0.0}, "idw_px must be positive"),
    ({"scale": 0.0}, r"render scale must be in \(0, 4\], got 0.0"),
])
def test_bad_render_options_are_named(options, message):
    with pytest.raises(InputError, match=message):
        RenderOptions(**options)


def test_cpu_and_cuda_agree(rng):
    devices = warp_devices()
    if len(devices) < 2:
        pytest.skip("no CUDA device")
    cloud = two_walls(rng)
    cam = small_camera([-0.1, 0.01, 0.0, 0.0, 0.0])
    pose = Pose.from_heading(ORIGIN, 1.0, 2.0)
    a = Renderer(cloud, device="cpu").render(cam, pose)
    b = Renderer(cloud, device="cuda").render(cam, pose)
    assert np.array_equal(a.valid, b.valid)
    assert np.mean(np.abs(a.depth - b.depth)[a.valid] < 1e-4) > 0.995  # FMA contraction differs at 1e-6 m
    assert np.mean(np.abs(a.gray - b.gray)[a.valid] < 1e-3) > 0.995


DENSE_AND_PJLAB = [c for c in realdata_cases() if c["source"] in ("hku-mlcc", "pjlab-sensorscalib")]


@pytest.fixture(scope="module")
def real_renderers(realdata):
    from roadreg.io import read_cloud

    cache = {}

    def get(rel):
        if rel not in cache:
            cache[rel] = Renderer(read_cloud(realdata / rel), device="cpu")
        return cache[rel]

    return get


@pytest.mark.parametrize("case", DENSE_AND_PJLAB, ids=[c["id"] for c in DENSE_AND_PJLAB])
def test_real_view_lines_up_best_at_the_true_pose(realdata, real_renderers, case):
    from roadreg.io import read_image
    from roadreg.io.images import to_gray_float
    from roadreg.similarity import gradient_correlation

    renderer = real_renderers(case["cloud"])
    cam = Camera(case["width"], case["height"], np.array(case["K"]), np.array(case["dist"]))
    pose = Pose(np.array(case["T_cam_from_world"]))
    photo = to_gray_float(read_image(realdata / case["image"]))
    opts = RenderOptions(scale=0.5 if case["kind"] == "dense-map" else 0.25)

    def score(p: Pose) -> float:
        view = renderer.render(cam, p, opts)
        small = cv2.resize(photo, view.camera.size, interpolation=cv2.INTER_AREA)
        return gradient_correlation(view.gray, small, view.valid)

    true = score(pose)
    off = []
    for axis in (0, 1):  # 1 deg about the camera's x (pitch) and y (yaw) axes, both signs
        for sign in (1, -1):
            v = np.zeros(3)
            v[axis] = sign * np.radians(1.0)
            off.append(score(Pose(np.block([[so3_exp(v), np.zeros((3, 1))], [np.zeros((1, 3)), 1]]) @ pose.T_cam_from_world)))
    assert true > max(off), (true, off)


def test_image_weights_keep_texture_where_the_photo_has_it():
    """The paper's weights favour nearer points, which on an oblique road (with range noise, which the
    z-buffer turns into a bias towards the camera) moves painted edges; image-space weights do not."""
    import cv2

    from roadreg.io.images import to_gray_float
    from roadreg.render.fill import fill_holes
    from roadreg.synth import SynthOptions, generate_scene

    s = generate_scene("intersection", 1, SynthOptions(width=960, height=540, points=600_000, distortion=False))
    renderer = Renderer(s.cloud, device="cpu")
    photo = to_gray_float(s.image_bgr)

    def edges(img):
        g = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.5)
        return np.hypot(cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1))

    window = cv2.createHanningWindow((960, 540), cv2.CV_32F)
    shifts = {}
    for weights in ("paper", "image"):
        view = renderer.render(s.camera, s.pose, RenderOptions(weights=weights))
        (dx, dy), _ = cv2.phaseCorrelate(edges(photo), edges(fill_holes(view.gray, view.valid)), window)
        shifts[weights] = np.hypot(dx, dy)
    # measured at 1280x720: paper 1.14 px, image 0.10 px
    assert shifts["paper"] > 0.6 and shifts["image"] < 0.3


@pytest.mark.parametrize("device", warp_devices())
def test_oblique_ground_keeps_its_texture_in_place(device, rng):
    """Ground 20-45 m ahead of a camera 6 m up: a pixel spans 0.2-0.8 m of depth, more than xi, so the
    paper's depth foreground keeps only each window's near side; stripes then shift by about the radius
    towards the image bottom. The rendered stripes must sit where the exact ray-ground hits put them."""
    spacing, period = 0.1, 10.0
    gx, gy = np.meshgrid(np.arange(5.0, 90.0, spacing), np.arange(-12.0, 12.0, spacing))
    x = gx.ravel() + rng.uniform(-0.3, 0.3, gx.size) * spacing
    y = gy.ravel() + rng.uniform(-0.3, 0.3, gx.size) * spacing
    stripe = (np.floor(x / (period / 2)) % 2 == 0).astype(np.uint8)
    cloud = PointCloud.from_world(np.stack([x, y, np.zeros_like(x)], 1) + ORIGIN,
                                  rgb=np.repeat((40 + 170 * stripe)[:, None], 3, 1))
    cam = Camera(320, 240, [[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    pose = Pose.from_heading(ORIGIN + [0.0, 0.0, 6.0], 0.0, 10.0, 0.0)
    rays = cam.ray_map().astype(np.float64) @ pose.R
    s = -6.0 / rays[..., 2]
    hits = pose.centre_world + rays * s[..., None]
    exact = np.floor((hits[..., 0] - ORIGIN[0]) / (period / 2)) % 2 == 0
    far = (s > 20.0) & (s < 45.0) & (np.abs(hits[..., 1] - ORIGIN[1]) < 10.0)
    view = Renderer(cloud, device=device).render(cam, pose)
    assert view.valid[far].all()
    err = np.linalg.norm(view.xyz_world - hits, axis=-1)[far]
    assert np.median(err) < 0.01 and np.percentile(err, 95) < 0.3  # along grazing rays (~8 deg to the ground)
    light = view.gray > 0.5
    wrong = [np.mean(light[far] != np.roll(exact, k, axis=0)[far]) for k in range(-6, 7)]
    assert np.argmin(wrong) == 6, f"stripes shifted by {np.argmin(wrong) - 6} rows"
    assert wrong[6] < 0.03  # direct projection, which has no window at all: 1.5 %
    paper = Renderer(cloud, device=device).render(cam, pose, RenderOptions(foreground="depth")).gray > 0.5
    wrong = [np.mean(paper[far] != np.roll(exact, k, axis=0)[far]) for k in range(-6, 7)]
    assert np.argmin(wrong) - 6 <= -2  # the paper's foreground: texture moved towards the camera
