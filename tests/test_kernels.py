"""Each Warp kernel against its NumPy twin (roadreg.kernels.reference), on CPU always and CUDA when present."""
import numpy as np
import pytest

from conftest import warp_devices
from roadreg.camera import Camera
from roadreg.kernels import reference as ref
from roadreg.kernels.zbuffer import MORTON_BITS, MORTON_CELLS
from roadreg.pose import Pose
from roadreg.render import RenderOptions, Renderer
from roadreg.render.params import camera_params, to_warp_struct
from roadreg.render.values import point_values
from scenes import plane_cloud

DEVICES = warp_devices()
K = np.array([[700.0, 0.3, 319.5], [0.0, 705.0, 239.5], [0.0, 0.0, 1.0]])
CAMERAS = {
    "pinhole": Camera(640, 480, K),
    "five": Camera(640, 480, K, [-0.28, 0.09, 0.001, -0.0006, -0.01]),
    "rational-prism-tilt": Camera(640, 480, K, [0.1, -0.05, 0.001, 0.0005, 0.01, 0.2, -0.04, 0.01,
                                                0.001, -0.0005, 0.0008, 0.0003, 0.01, -0.005]),
    "fisheye": Camera(640, 480, K, [0.05, -0.01, 0.002, -0.0005], "fisheye"),
}


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", list(CAMERAS))
def test_project_points_matches_twin_and_opencv(device, name, rng):
    import warp as wp

    from roadreg.kernels.camera import project_points

    cam = CAMERAS[name]
    params = camera_params(cam)
    pts = rng.uniform([-12, -9, 0.5], [12, 9, 30], size=(5000, 3)).astype(np.float32)
    R = np.eye(3, dtype=np.float32)
    t = np.zeros(3, dtype=np.float32)
    uv_w = wp.zeros(len(pts), dtype=wp.vec2, device=device)
    ok_w = wp.zeros(len(pts), dtype=wp.int32, device=device)
    wp.launch(kernel=project_points, dim=len(pts),
              inputs=[wp.array(pts, dtype=wp.vec3, device=device), wp.mat33(*R.ravel()), wp.vec3(*t), to_warp_struct(params)],
              outputs=[uv_w, ok_w], device=device)
    uv_k, ok_k = uv_w.numpy(), ok_w.numpy().astype(bool)
    uv_r, ok_r = ref.project_points(pts, R, t, params)
    uv_cv, _ = cam.project(pts.astype(np.float64))
    assert np.array_equal(ok_k, ok_r)
    assert ok_k.sum() > 1000
    # float32 kernel vs float64 twin at |u| <= ~2000 px: 1e-3 px; the twin vs OpenCV itself: 1e-6 px.
    assert np.abs(uv_k[ok_k] - uv_r[ok_k]).max() < 1e-3
    assert np.abs(uv_r[ok_r] - uv_cv[ok_r]).max() < 1e-6


def scene(rng):
    """A plane at 8 m behind a smaller plane at 5 m, seen by a distorted camera."""
    cam = Camera(160, 120, [[130.0, 0, 79.5], [0, 130.0, 59.5], [0, 0, 1]], [-0.2, 0.05, 0.0, 0.0, 0.0])
    far = plane_cloud(rng, 8.0, 5.0, 0.09)
    near = plane_cloud(rng, 5.0, 1.0, 0.05)
    xyz = np.concatenate([far.xyz_world, near.xyz_world])
    rgb = np.concatenate([far.rgb, near.rgb // 2])
    from roadreg.cloud import PointCloud

    cloud = PointCloud.from_world(xyz, rgb=rgb)
    pose = Pose.from_heading(np.array([500000.0, 4000000.0, 100.0]), 2.0, 1.0, 0.5)
    return cam, cloud, pose


@pytest.mark.parametrize("device", DEVICES)
def test_points_are_stored_in_morton_order(device, rng):
    _, cloud, _ = scene(rng)
    renderer = Renderer(cloud, device=device)
    order = renderer.order.numpy()
    assert np.array_equal(np.sort(order), np.arange(len(cloud)))  # a permutation of the cloud
    lo = cloud.xyz_local.min(axis=0)
    cells_per_m = MORTON_CELLS / float((cloud.xyz_local.max(axis=0) - lo).max())
    codes = ref.morton_codes(cloud.xyz_local, lo, cells_per_m, bits=MORTON_BITS)
    assert np.array_equal(order, np.argsort(codes, kind="stable"))  # the radix sort is stable too
    assert np.array_equal(renderer.points.numpy()[:, :3], cloud.xyz_local[order])


@pytest.mark.parametrize("device", DEVICES)
def test_zbuffer_and_resolve_match_twin(device, rng):
    cam, cloud, pose = scene(rng)
    renderer = Renderer(cloud, device=device)
    buf, rcam, _ = renderer.render_device(cam, pose, RenderOptions(radius=2))
    params = camera_params(rcam)
    R = pose.R.astype(np.float32)
    t = (pose.R @ cloud.origin + pose.t).astype(np.float32)
    order = renderer.order.numpy()
    stored = cloud.xyz_local[order]  # keys hold storage indices
    keys_r = ref.zbuffer(stored, R, t, params, far=2000.0)
    keys_k = buf.keys.numpy()
    same = keys_k == keys_r
    # float32 (kernel) vs float64-then-float32 (twin) depths can differ by one 0.1 mm unit or move a point
    # across a pixel border at rounding level: a handful of pixels, never more than 0.5 %.
    assert same.mean() > 0.995
    depth_units = lambda k: (k >> np.uint64(32)).astype(np.int64)  # noqa: E731
    both = (keys_k != ref.EMPTY_KEY) & (keys_r != ref.EMPTY_KEY)
    assert np.abs(depth_units(keys_k[both]) - depth_units(keys_r[both])).max() <= 5000  # 0.5 m: the two walls
    pp_r, idx_r = ref.resolve(keys_k, stored, point_values(cloud, "rgb")[order], R, t, order)
    assert np.array_equal(buf.pixel_index.numpy(), idx_r)  # the cloud's own indices
    assert np.allclose(buf.pixel_points.numpy(), pp_r, atol=1e-5)


def test_occupied_runs_match_twin(rng):
    """The CPU's row runs (each pixel's next occupied column) over the padded z-buffer, border included."""
    cam, cloud, pose = scene(rng)
    renderer = Renderer(cloud, device="cpu")
    buf, _, _ = renderer.render_device(cam, pose, RenderOptions())
    points = buf.padded_points.numpy()
    occupied = buf.pixel_points.numpy()[..., 2] > 0
    assert 0.2 < occupied.mean() < 0.9  # runs of holes to step over
    assert np.array_equal(buf.image.next_col.numpy(), ref.occupied_runs(points))


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("appearance", ["rgb", "headlight", "sky", "depth"])
@pytest.mark.parametrize("radius", [1, 3, None])
@pytest.mark.parametrize("weights", ["paper", "image"])
@pytest.mark.parametrize("foreground", ["plane", "depth"])
def test_neighbor_render_matches_twin(device, rng, appearance, radius, weights, foreground):
    cam, cloud, pose = scene(rng)
    renderer = Renderer(cloud, device=device)
    opts = RenderOptions(radius=radius, appearance=appearance, xi=0.3, xi_rel=0.02, weights=weights,
                         foreground=foreground)
    idw = {"idw_px": opts.idw_px if weights == "image" else 0.0, "focal": cam.fx, "xi_rel": 0.02,
           "plane_layer": foreground == "plane"}
    buf, rcam, _ = renderer.render_device(cam, pose, opts)
    R = pose.R.astype(np.float32)
    t = (pose.R @ cloud.origin + pose.t).astype(np.float32)
    pp = buf.pixel_points.numpy().astype(np.float64)
    if radius is None:
        rmap = buf.radius.numpy()  # the radius each pixel used, after growing past windows of < 3 points
        assert rmap.min() >= 1 and rmap.max() <= opts.max_radius
        outs = [ref.neighbor_render(pp, buf.pixel_index.numpy(), ref.window_min(pp, r), rcam.ray_map(), R, t,
                                    pose.R @ [0, 0, 1], r, 0.3, {"rgb": 0, "headlight": 1, "sky": 2, "depth": 3}[appearance], 5.0,
                                    **idw)
                for r in range(1, opts.max_radius + 1)]
        want = {k: np.choose(rmap - 1, [o[k] if o[k].ndim == 2 else o[k][..., 0] for o in outs]) if outs[0][k].ndim == 2
                else np.stack([np.choose(rmap - 1, [o[k][..., j] for o in outs]) for j in range(3)], -1)
                for k in outs[0]}
    else:
        dmin = ref.window_min(pp, radius)
        if not renderer.use_tiled:  # the tiled kernel takes its window minimum in shared memory
            assert np.allclose(buf.depth_min.numpy(), dmin)
        want = ref.neighbor_render(pp, buf.pixel_index.numpy(), dmin, rcam.ray_map(), R, t, pose.R @ [0, 0, 1],
                                   radius, 0.3, {"rgb": 0, "headlight": 1, "sky": 2, "depth": 3}[appearance], 5.0, **idw)
    got_count = buf.count.numpy()
    if radius is None:
        assert np.all((got_count >= 3) | (rmap == opts.max_radius) | (got_count == 0))
    assert np.array_equal(got_count, want["count"])  # foreground counts are discrete: exact
    valid = got_count > 0
    assert valid.mean() > 0.5
    # Plane-fit decisions sit on thresholds (planarity, grazing angle, xi): allow 0.5 % of pixels to differ.
    depth_ok = np.abs(buf.depth.numpy() - want["depth"]) < 1e-3  # 1 mm: float32 moments at 5-8 m
    gray_ok = np.abs(buf.gray.numpy() - want["gray"]) < 2e-3
    xyz_ok = np.linalg.norm(buf.xyz_local.numpy() - want["xyz_local"], axis=-1) < 2e-3
    for ok in (depth_ok, gray_ok, xyz_ok):
        assert ok[valid].mean() > 0.995
    src_ok = buf.source.numpy() == want["source"]
    assert src_ok[valid].mean() > 0.99  # nearest-point ties flip with float32 distances


@pytest.mark.parametrize("radius", [1, 3, 4])
def test_tiled_kernel_matches_simt_kernel_bit_for_bit(rng, radius):
    """The shared-memory kernel (CUDA's fast path) against the plain one, on the CPU through Warp's
    experimental CPU blocks; on CUDA the twin tests above already run the tiled path. The tiled kernel visits
    every window pixel, the plain one on the CPU only the occupied ones (kernels.neighbor.ZImage): skipping
    the empty ones must not change a bit."""
    import warp as wp

    cam, cloud, pose = scene(rng)
    previous = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        plain = Renderer(cloud, device="cpu")
        tiled = Renderer(cloud, device="cpu")
        tiled.use_tiled = True
        a = plain.render(cam, pose, RenderOptions(radius=radius)).as_npz_dict()
        b = tiled.render(cam, pose, RenderOptions(radius=radius)).as_npz_dict()
    finally:
        wp.config.enable_cpu_blocks = previous
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
