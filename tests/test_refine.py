"""Refinement: residual kernel vs its twin, analytic vs numeric Jacobian, the edge field, and convergence
when the photo's edges are the cloud's own (the machinery, free of any modality gap)."""
import numpy as np
import pytest
from conftest import warp_devices
from roadreg.kernels import reference as ref

from roadreg.edges import EdgeField
from roadreg.errors import InputError
from roadreg.pose import Pose, se3_exp
from roadreg.io.images import to_gray_float
from roadreg.refine import RefineOptions, refine
from roadreg.refine.residuals import EdgeResiduals
from roadreg.render import Renderer
from roadreg.render.fill import fill_holes
from roadreg.synth import SynthOptions, generate_scene

K = np.array([[820.0, 0.0, 639.5], [0.0, 818.0, 359.5], [0.0, 0.0, 1.0]])


def _problem(rng, n=2000):
    pts = rng.uniform([-15, -8, 4], [15, 8, 60], (n, 3))
    q0 = rng.uniform([0, 0], [1280, 720], (n, 2))
    a = rng.uniform(0, 2 * np.pi, n)
    return pts, q0, np.stack([np.cos(a), np.sin(a)], 1)


@pytest.mark.parametrize("device", warp_devices())
def test_point_to_line_kernel_matches_twin(device, rng):
    import warp as wp
    from roadreg.kernels.edge_residual import point_to_line

    pts, q0, nrm = _problem(rng)
    R = se3_exp(np.r_[0, 0, 0, 0.1, -0.2, 0.05])[:3, :3]
    t = np.array([0.3, -0.2, 1.0])
    res = wp.zeros(len(pts), dtype=float, device=device)
    jac = wp.zeros((len(pts), 6), dtype=float, device=device)
    wp.launch(kernel=point_to_line, dim=len(pts),
              inputs=[wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device), wp.mat33(*R.astype(np.float32).ravel()),
                      wp.vec3(*t.astype(np.float32)), K[0, 0], K[1, 1], K[0, 2], K[1, 2],
                      wp.array(q0.astype(np.float32), dtype=wp.vec2, device=device),
                      wp.array(nrm.astype(np.float32), dtype=wp.vec2, device=device)],
              outputs=[res, jac], device=device)
    r_ref, J_ref = ref.point_to_line(pts.astype(np.float32), R.astype(np.float32), t.astype(np.float32),
                                     K[0, 0], K[1, 1], K[0, 2], K[1, 2], q0.astype(np.float32), nrm.astype(np.float32))
    # float32 kernel at |p - q0| up to ~1500 px: 1e-3 px; the Jacobian relative to its own scale: 1e-5
    assert np.abs(res.numpy() - r_ref).max() < 1e-3
    assert np.abs(jac.numpy() - J_ref).max() < 1e-5 * np.abs(J_ref).max()


def test_analytic_jacobian_matches_finite_differences(rng):
    pts, q0, nrm = _problem(rng, 300)
    T = se3_exp(np.r_[0.2, -0.1, 0.5, 0.05, 0.1, -0.02])

    def residual(delta):
        Td = se3_exp(delta) @ T
        return ref.point_to_line(pts, Td[:3, :3], Td[:3, 3], K[0, 0], K[1, 1], K[0, 2], K[1, 2], q0, nrm)[0]

    _, J = ref.point_to_line(pts, T[:3, :3], T[:3, 3], K[0, 0], K[1, 1], K[0, 2], K[1, 2], q0, nrm)
    h = 1e-6
    num = np.stack([(residual(h * e) - residual(-h * e)) / (2 * h) for e in np.eye(6)], 1)
    assert np.abs(num - J).max() < 1e-5 * np.abs(J).max()


def test_edge_field_fits_lines_and_finds_nearest_edges():
    mask = np.zeros((120, 160), bool)
    u = np.arange(20, 140)
    v = np.round(30 + 0.25 * (u - 20)).astype(int)  # a line of slope 1/4
    mask[v, u] = True
    field = EdgeField.from_mask(mask)
    q0, n, dist, straight = field.lookup(np.array([[80.0, 60.0], [80.0, 45.0], [500.0, 10.0]]))
    true_n = np.array([-0.25, 1.0]) / np.hypot(0.25, 1.0)
    assert abs(abs(n[0] @ true_n) - 1.0) < 1e-3 and straight[0] > 0.95
    # the point (80, 60) lies 15 px below the line at u = 80 (v = 45): distance along the normal ~ 14.55
    assert abs(abs((np.array([80.0, 60.0]) - q0[0]) @ n[0]) - 15.0 / np.hypot(0.25, 1.0)) < 0.5
    assert dist[1] < 1.01 and np.isinf(dist[2])
    # the normals at edge pixels alone (no distance transform) are the field's own
    on_line = np.stack([u[::7], v[::7]], 1).astype(float)
    from roadreg.edges import edge_normals
    assert np.allclose(edge_normals(mask, on_line), field.lookup(on_line)[1])
    with pytest.raises(ValueError, match="not edge pixels"):
        edge_normals(mask, np.array([[5.0, 5.0]]))


def test_residuals_object_agrees_with_the_twin(rng):
    pts, q0, nrm = _problem(rng, 500)
    origin = np.array([445000.0, 4420000.0, 30.0])
    camera = type("Cam", (), {"K": K})()
    res = EdgeResiduals(pts + origin, camera, origin)
    res.set_lines(q0, nrm, np.ones(len(pts), bool))
    T = Pose.from_heading(origin + [0, 0, 0.0], 90.0, 0.0).T_cam_from_world
    Rl, tl = res.local_pose(T)
    r, J = res.evaluate(np.zeros(6), T)
    r_ref, J_ref = ref.point_to_line(pts, Rl, tl, K[0, 0], K[1, 1], K[0, 2], K[1, 2], q0, nrm)
    far = (pts @ Rl.T + tl)[:, 2] > 1.0  # float32 samples within 1 m of the image plane amplify rounding
    assert far.sum() > 100
    # float32: 1e-6 relative to each residual (some project far outside the image), plus 1e-3 px
    assert np.all((np.abs(r - r_ref) < 1e-3 + 1e-6 * np.abs(r_ref))[far])
    assert np.abs(J - J_ref)[far].max() < 1e-4 * np.abs(J_ref[far]).max()


@pytest.fixture(scope="module")
def self_scene():
    s = generate_scene("intersection", 1, SynthOptions(width=960, height=540, points=600_000, distortion=False))
    renderer = Renderer(s.cloud, device="cpu")
    view = renderer.render(s.camera, s.pose)
    return s, renderer, fill_holes(view.gray, view.valid)


@pytest.mark.parametrize("method", ["photometric", "edges"])
def test_refine_converges_when_the_photo_shows_the_cloud_itself(self_scene, method):
    s, renderer, photo = self_scene
    start = s.pose.perturbed(np.r_[0.0, 0.0, 0.0, np.radians(1.0) * np.array([0.6, 0.0, 0.8])])
    T = start.T_world_from_cam.copy()
    T[:3, 3] += [0.15, -0.1, 0.05]
    start = Pose(np.linalg.inv(T))
    out = refine(renderer, s.camera, photo, start, RefineOptions(method=method))
    assert out.success, out.reason
    # from 1 deg / 0.19 m: measured 0.03 deg / 0.01 m (edges)
    assert out.pose.rotation_error_deg(s.pose) < 0.15 and out.pose.centre_error_m(s.pose) < 0.05
    assert out.rms_px < 1.5 and out.inlier_fraction > 0.6 and out.sigma_rot_deg < 0.1


def test_a_refinement_that_moves_further_than_allowed_fails(self_scene):
    """The photometric refinement brings a 1 deg start back (test above); allowed 0.5 deg, it must say so."""
    s, renderer, photo = self_scene
    start = s.pose.perturbed(np.r_[0.0, 0.0, 0.0, np.radians(1.0) * np.array([0.6, 0.0, 0.8])])
    out = refine(renderer, s.camera, photo, start, RefineOptions(max_move_deg=0.5))
    assert not out.success and out.pose is None and out.left_start
    assert "photometric: the refined pose is 1.0 deg / 0.00 m from the start (allowed 0.5 deg" in out.reason


def test_edge_refinement_renders_once_per_scale(self_scene, monkeypatch):
    """Levels at the scale of the one before keep the lifted 3D samples: a render per distinct scale, plus one
    per coarse start's end pose for the choice among them (the initial pose's coarse view is reused)."""
    s, renderer, photo = self_scene
    sizes = []
    real_render = renderer.render

    def counting_render(camera, pose, options=None):
        sizes.append(camera.size)
        return real_render(camera, pose, options)

    monkeypatch.setattr(renderer, "render", counting_render)
    levels = ((0.5, 5.0), (1.0, 4.0), (1.0, 2.5), (1.0, 2.0))
    start = s.pose.perturbed(np.r_[0.05, 0.0, 0.0, 0.0, np.radians(0.3), 0.0])
    for coarse, expected in (((), [(480, 270), (960, 540)]),
                             ((((0.25, 6.0),),), [(240, 135), (240, 135), (480, 270), (960, 540)])):
        sizes.clear()
        out = refine(renderer, s.camera, photo, start, RefineOptions(method="edges", levels=levels,
                                                                     coarse_starts=coarse))
        assert out.success, out.reason
        assert sizes == expected
        assert out.pose.rotation_error_deg(s.pose) < 0.1


def test_a_coarse_start_whose_view_is_less_alike_is_not_taken(self_scene, monkeypatch):
    """A coarse start that ends 2 deg off (forced here) loses to the initial pose on the NCC at a quarter
    scale, and the levels converge from there; started from that coarse end itself, they do not."""
    import roadreg.refine.edges as edges

    s, renderer, photo = self_scene
    real_step = edges.solve_step

    def misled_step(res, T, *args):
        if res.camera.width == 240:  # the quarter scale: thrown 2 deg off in yaw
            T_off = Pose(T).perturbed(np.r_[0.0, 0.0, 0.0, 0.0, np.radians(2.0), 0.0]).T_cam_from_world
            return T_off, 2.0, 0.0
        return real_step(res, T, *args)

    monkeypatch.setattr(edges, "solve_step", misled_step)
    start = s.pose.perturbed(np.r_[0.05, 0.0, 0.0, 0.0, np.radians(0.3), 0.0])
    levels = ((0.5, 5.0), (1.0, 4.0), (1.0, 2.5))
    out = refine(renderer, s.camera, photo, start, RefineOptions(method="edges", levels=levels, rounds=1,
                                                                 coarse_starts=(((0.25, 6.0),),)))
    assert out.success and out.pose.rotation_error_deg(s.pose) < 0.1  # measured 0.022 deg
    misled = start.perturbed(np.r_[0.0, 0.0, 0.0, 0.0, np.radians(2.0), 0.0])
    out = refine(renderer, s.camera, photo, misled, RefineOptions(method="edges", levels=levels, rounds=1,
                                                                  coarse_starts=()))
    assert not out.success or out.pose.rotation_error_deg(s.pose) > 0.5  # measured 2.48 deg


def test_direction_bins_and_polarity_pick_the_edge_that_runs_like_the_sample():
    """A sample at (55, 55) whose edge runs vertically: the nearest edge (a horizontal one, 3 px away) is not
    its match, the vertical one 5 px away is; of two vertical edges, polarity picks the one of its sign."""
    mask = np.zeros((120, 160), bool)
    mask[52, 20:140] = True  # horizontal, 3 px from the sample
    mask[10:110, 60] = True  # vertical, 5 px
    sample, vertical = np.array([[55.0, 55.0]]), np.array([[1.0, 0.0]])
    plain = EdgeField.from_mask(mask)
    assert abs(plain.lookup(sample)[2][0] - 3.0) < 1e-6
    binned = EdgeField.from_mask(mask, bins=12)
    q0, n, dist, _ = binned.lookup(sample, vertical)
    assert abs(dist[0] - 5.0) < 1e-6 and abs(abs(n[0, 0]) - 1.0) < 1e-6 and abs(q0[0, 0] - 60.0) < 1e-6

    step = np.zeros((120, 160), np.float32)
    step[:, 50:] = 1.0  # dark -> bright going right at u = 50 (gradient +u), bright -> dark at 64 (gradient -u)
    step[:, 64:] = 0.0
    edges = np.zeros((120, 160), bool)
    edges[10:110, [50, 64]] = True
    from roadreg.edges import edges_and_gradient
    oriented = EdgeField.from_mask(edges, bins=12, gradient=edges_and_gradient(step)[1])
    for normal, expected_u in (([1.0, 0.0], 50.0), ([-1.0, 0.0], 64.0)):
        q0, n, dist, _ = oriented.lookup(np.array([[58.0, 55.0]]), np.array([normal]))
        assert abs(q0[0, 0] - expected_u) < 1e-6 and n[0] @ normal > 0.99


def test_photometric_refinement_lifts_the_finest_level_again_partway(self_scene, monkeypatch):
    """photometric_final_lifts renders the finest level that many times, its rounds split between them; the
    levels before it take photometric_coarse_rounds each."""
    import roadreg.refine.photometric as photometric

    s, renderer, photo = self_scene
    sizes, solves = [], []
    real_render, real_solve = renderer.render, photometric.solve_step

    def counting_render(camera, pose, options=None):
        sizes.append(camera.size)
        return real_render(camera, pose, options)

    def counting_solve(res, *args, **kwargs):
        solves.append(res.camera.size)
        return real_solve(res, *args, **kwargs)

    monkeypatch.setattr(renderer, "render", counting_render)
    monkeypatch.setattr(photometric, "solve_step", counting_solve)
    opts = RefineOptions(photometric_levels=((0.5, 1.5), (1.0, 1.0)), photometric_wide_start=(), photometric_rounds=4,
                         photometric_coarse_rounds=3, photometric_final_lifts=2, converged_deg=0.0, converged_m=0.0)
    out = refine(renderer, s.camera, photo, s.pose.perturbed(np.r_[0.05, 0.0, 0.0, 0.0, np.radians(0.3), 0.0]), opts)
    assert out.success, out.reason
    # one lift at half scale, two at full scale, then the final full-size render of the NCC score
    assert sizes == [(480, 270), (960, 540), (960, 540), (960, 540)]
    assert solves == [(480, 270)] * 3 + [(960, 540)] * 4  # no convergence stop: every round, 2 per full-scale lift
    assert out.pose.rotation_error_deg(s.pose) < 0.1


def test_photometric_refinement_on_a_synthetic_photo():
    """The real task: a photo under another sun, with moved cars and lens distortion, from the issue's
    1 deg / 0.5 m, to its 0.05 deg / 0.03 m."""
    s = generate_scene("intersection", 2, SynthOptions(width=1280, height=720, points=1_000_000))
    renderer = Renderer(s.cloud, device="cpu")
    d = np.random.default_rng(2).normal(size=6)
    d[:3] *= 0.5 / np.linalg.norm(d[:3])
    d[3:] *= np.radians(1.0) / np.linalg.norm(d[3:])
    start = s.pose.perturbed(d)
    assert start.rotation_error_deg(s.pose) > 0.99 and start.centre_error_m(s.pose) > 0.49
    out = refine(renderer, s.camera, to_gray_float(s.image_bgr), start)
    assert out.success, out.reason
    # measured 0.016 deg / 0.007 m (stop 9's schedule 0.024 / 0.010); 0.23 deg without the heavily blurred second run
    assert out.pose.rotation_error_deg(s.pose) < 0.05 and out.pose.centre_error_m(s.pose) < 0.03


@pytest.mark.parametrize("method,word", [("photometric", "texture"), ("edges", "edge")])
def test_refine_fails_with_a_reason_when_nothing_lines_up(self_scene, method, word):
    s, renderer, _ = self_scene
    blank = np.full((s.camera.height, s.camera.width), 0.5, np.float32)
    out = refine(renderer, s.camera, blank, s.pose, RefineOptions(method=method))
    assert not out.success and out.pose is None and word in out.reason and not out.left_start


def test_refine_options_are_checked():
    with pytest.raises(InputError, match="edge extractor"):
        RefineOptions(edges="sam")
    with pytest.raises(InputError, match="levels"):
        RefineOptions(levels=((2.0, 3.0),))
    with pytest.raises(InputError, match="refinement method"):
        RefineOptions(method="sam")
    with pytest.raises(InputError, match="photometric_wide_start"):
        RefineOptions(photometric_wide_start=((0.25, -1.0),))
    with pytest.raises(InputError, match="photometric_samples"):
        RefineOptions(photometric_samples=10)
    with pytest.raises(InputError, match="blas_threads"):
        RefineOptions(blas_threads=0)
    with pytest.raises(InputError, match="photometric_coarse_rounds"):
        RefineOptions(photometric_coarse_rounds=0)
    with pytest.raises(InputError, match="photometric_final_lifts"):
        RefineOptions(photometric_final_lifts=0)
    with pytest.raises(InputError, match="photometric_final_lifts"):
        RefineOptions(photometric_rounds=2, photometric_final_lifts=3)
    with pytest.raises(InputError, match="max_move_deg"):
        RefineOptions(max_move_deg=0.0)
    with pytest.raises(InputError, match="shaded_levels"):
        RefineOptions(shaded_levels=((0.0, 4.0),))
    with pytest.raises(InputError, match="coarse_starts"):
        RefineOptions(coarse_starts=(((0.25, 6.0),), ()))
    with pytest.raises(InputError, match="coarse_check_scale"):
        RefineOptions(coarse_check_scale=0.0)
    with pytest.raises(InputError, match="direction_bins"):
        RefineOptions(direction_bins=0)


def test_shaded_views_get_edges_without_polarity_or_the_ncc_choice():
    """Headlight shading need not follow the photo's brightness, and shaded views score alike at the truth and
    off it: their own levels run, with nothing chosen by NCC and, by default, no quarter scale."""
    assert min(scale for scale, _ in RefineOptions().shaded_levels) >= 0.5
    opts = RefineOptions(coarse_starts=(((0.25, 6.0),), ((0.125, 8.0),)), levels=((1.0, 3.0),),
                         shaded_levels=((0.5, 6.0), (1.0, 2.0)))
    shaded = opts.for_shaded_views("edges")
    assert shaded.method == "edges" and not shaded.edge_polarity and shaded.coarse_starts == ()
    assert shaded.levels == ((0.5, 6.0), (1.0, 2.0))
    assert opts.edge_polarity and opts.for_shaded_views("views").method == "views"


@pytest.mark.parametrize("method,near_share", [("canny", 0.95), ("lsd", 0.95), ("hed", 0.9)])
def test_edge_extractors_find_a_square_on_any_exposure(method, near_share):
    """HED also draws a weaker ghost ridge 8 px outside the square's right side (its coarse side outputs; the
    export tool checks the port against the wheel's Keras model): 94 % of its edge pixels lie on the square."""
    from roadreg.edges import edge_mask

    yy, xx = np.mgrid[0:120, 0:160]
    square = ((xx >= 40) & (xx < 120) & (yy >= 30) & (yy < 90)).astype(np.float32)
    border = np.zeros_like(square, bool)
    border[29:31, 40:120] = border[89:91, 40:120] = border[30:90, 39:41] = border[30:90, 119:121] = True
    for gain, offset in ((1.0, 0.0), (0.2, 0.6)):  # the same edges bright or dim: thresholds adapt
        m = edge_mask(square * gain + offset, method)
        near = (np.abs(yy - 30) <= 2) | (np.abs(yy - 89) <= 2) | (np.abs(xx - 40) <= 2) | (np.abs(xx - 119) <= 2)
        assert m.sum() > 150 and np.mean(near[m]) > near_share


def test_refinement_is_deterministic_for_a_seed(self_scene):
    s, renderer, photo = self_scene
    start = s.pose.perturbed(np.r_[0.05, 0.0, -0.05, np.radians(0.3), 0.0, 0.0])
    # the two photometric runs in two threads and one after the other: the same pose, bit for bit
    a, b = (refine(renderer, s.camera, photo, start, RefineOptions(seed=0, parallel_runs=p)) for p in (True, False))
    assert np.array_equal(a.pose.T_cam_from_world, b.pose.T_cam_from_world)
    c = refine(renderer, s.camera, photo, start, RefineOptions(seed=1))  # other sample subsets, same answer
    assert c.pose.rotation_error_deg(a.pose) < 0.05 and c.pose.centre_error_m(a.pose) < 0.02


def test_edge_levels_made_in_the_background_give_the_same_pose(self_scene, monkeypatch):
    """The photo's edge fields per scale, made in a background thread while the coarse starts run, end at the
    pose of fields made where first needed, bit for bit; each scale's field is made once."""
    import threading

    import roadreg.refine.edges as edges

    s, renderer, photo = self_scene
    start = s.pose.perturbed(np.r_[0.05, 0.0, 0.0, 0.0, np.radians(0.3), 0.0])
    opts = RefineOptions(method="edges", coarse_starts=(((0.25, 6.0),), ((0.125, 8.0), (0.25, 6.0))))
    made = []
    real_make = edges._LineFeatures._make_level

    def recording_make(self, scale):
        made.append((scale, threading.current_thread().name.startswith("roadreg-edge-levels")))
        return real_make(self, scale)

    monkeypatch.setattr(edges._LineFeatures, "_make_level", recording_make)
    background = refine(renderer, s.camera, photo, start, opts)
    assert sorted(made) == [(0.125, True), (0.25, True), (0.5, True), (1.0, True)]
    made.clear()
    monkeypatch.setattr(edges._LineFeatures, "prefetch", lambda self, scales, pool: None)
    in_turn = refine(renderer, s.camera, photo, start, opts)
    assert made == [(0.25, False), (0.125, False), (0.5, False), (1.0, False)]  # the order the runs need them
    assert background.success and in_turn.success
    assert np.array_equal(background.pose.T_cam_from_world, in_turn.pose.T_cam_from_world)
    assert background.pose.rotation_error_deg(s.pose) < 0.1


def _blas_thread_counts() -> set[int]:
    """The thread counts of the BLAS libraries loaded in this process (NumPy's and SciPy's OpenBLAS)."""
    from threadpoolctl import threadpool_info

    return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}


@pytest.mark.parametrize("blas_threads, inside", [(1, 1), (None, 2)])
def test_the_solves_run_on_the_options_blas_threads(self_scene, monkeypatch, blas_threads, inside):
    from threadpoolctl import threadpool_limits

    import roadreg.refine.photometric as photometric

    s, renderer, photo = self_scene
    seen = []
    real_solve = photometric.solve_step

    def recording_solve(*args, **kwargs):
        seen.extend(_blas_thread_counts())
        return real_solve(*args, **kwargs)

    monkeypatch.setattr(photometric, "solve_step", recording_solve)
    opts = RefineOptions(photometric_levels=((0.5, 1.5),), photometric_wide_start=(), photometric_rounds=2,
                         blas_threads=blas_threads)
    with threadpool_limits(limits=2, user_api="blas"):
        if _blas_thread_counts() != {2}:
            pytest.skip("the BLAS libraries cannot run two threads here")
        out = refine(renderer, s.camera, photo, s.pose, opts)
        after = _blas_thread_counts()
    assert out.success, out.reason
    assert seen and set(seen) == {inside}
    assert after == {2}  # the caller's setting is back once the refinement returns


def test_refinements_at_once_in_two_threads_leave_the_blas_setting_as_it_was():
    import threading

    from roadreg.refine.blas import blas_threads

    before = _blas_thread_counts()
    if max(before, default=1) < 2:
        pytest.skip("the BLAS libraries run one thread here: a limit of one cannot be told apart")
    a_inside, b_inside, a_left, b_left = (threading.Event() for _ in range(4))
    seen = {}

    def first():
        with blas_threads(1):
            a_inside.set()
            b_inside.wait(10)
            seen["first, inside"] = _blas_thread_counts()
        a_left.set()

    def second():
        a_inside.wait(10)
        with blas_threads(1):
            seen["second, inside while the first runs"] = _blas_thread_counts()
            b_inside.set()
            a_left.wait(10)
        b_left.set()

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(20)
    assert b_left.is_set()
    assert seen == {"first, inside": {1}, "second, inside while the first runs": {1}}
    assert _blas_thread_counts() == before  # nothing left limited once both are done


def test_a_bad_edge_network_file_is_named(tmp_path):
    from roadreg.edges import edge_mask
    from roadreg.errors import ModelError

    gray = np.full((48, 64), 0.5, np.float32)
    junk = tmp_path / "sam-boundary.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(ModelError, match=r"sam-boundary\.onnx: not a loadable ONNX model"):
        edge_mask(gray, "onnx", model=str(junk))
    with pytest.raises(ModelError, match=r"missing\.onnx: model file not found"):
        edge_mask(gray, "onnx", model=str(tmp_path / "missing.onnx"))
    with pytest.raises(InputError, match="needs edge_model"):
        RefineOptions(method="edges", edges="onnx")


def test_pose_sigmas_from_the_jacobian():
    """sigma^2 (J^T J)^-1 on the se(3) order (translation, rotation): the largest axis of each block, when each
    residual has a tile of its own (nothing shared)."""
    from roadreg.refine.geometry import sigmas

    scale = np.array([1.0, 2.0, 4.0, 100.0, 100.0, 200.0])  # px per m, px per rad
    J = np.vstack([np.diag(scale)] * 10)  # ten observations of each axis
    r = np.tile([2.0, -2.0], 30)  # residuals of 2 px
    uv = np.stack([np.arange(60) * 200.0, np.zeros(60)], 1)  # 200 px apart: one tile each at a 1280 px side
    sigma_r, sigma_t = sigmas(J, r, uv, 1280)
    sigma_px = 2.0 * np.sqrt(60 / 54)  # the residuals' sigma with 6 degrees of freedom taken by the fit
    assert sigma_t == pytest.approx(sigma_px / np.sqrt(10.0) / 1.0)  # the weakest translation axis
    assert sigma_r == pytest.approx(np.degrees(sigma_px / np.sqrt(10.0) / 100.0))
    J[:, 2] = 0.0  # an axis nothing observes
    assert sigmas(J, r, uv, 1280) == (float("inf"), float("inf"))


def test_pose_sigmas_count_an_error_that_a_tile_shares(rng):
    """Residuals that share an error within each image tile (40 tiles, neighbouring rows with alike Jacobians,
    as along one edge): the reported 1-sigma follows the fitted pose's actual scatter over 2,000 draws, which the
    independent-residual formula puts five times too low."""
    from roadreg.refine.geometry import sigmas

    tiles, per = 40, 25
    cell = np.repeat(np.arange(tiles), per)
    scale = np.array([50.0, 50.0, 20.0, 800.0, 800.0, 400.0])
    J = (rng.normal(size=(tiles, 6))[cell] + 0.3 * rng.normal(size=(cell.size, 6))) * scale
    # 8 x 5 tiles of 200 px: a tenth of a 2000 px side
    uv = np.stack([(cell % 8) * 200 + rng.uniform(1, 199, cell.size),
                   (cell // 8) * 200 + rng.uniform(1, 199, cell.size)], 1)
    fit = np.linalg.pinv(J)

    def errors() -> np.ndarray:  # 1 px shared by a tile, 0.3 px of each row's own
        return rng.normal(size=tiles)[cell] + 0.3 * rng.normal(size=cell.size)

    cov = np.cov(np.array([fit @ errors() for _ in range(2000)]).T)
    actual_t = np.sqrt(np.max(np.linalg.eigvalsh(cov[:3, :3])))
    actual_r = np.degrees(np.sqrt(np.max(np.linalg.eigvalsh(cov[3:, 3:]))))
    reported = []
    for _ in range(100):
        e = errors()
        reported.append(sigmas(J, e - J @ (fit @ e), uv, 2000))  # the residuals left by the fit
    sigma_r, sigma_t = np.median(reported, axis=0)
    # measured 0.91 / 0.94 of the actual scatter: the residuals left by the fit are a little smaller than the errors
    assert 0.75 < sigma_r / actual_r < 1.15 and 0.75 < sigma_t / actual_t < 1.15
    e = errors()
    r = e - J @ (fit @ e)
    independent_t = np.sqrt(np.sum(r**2) / (r.size - 6) * np.max(np.linalg.eigvalsh(np.linalg.inv(J.T @ J)[:3, :3])))
    assert independent_t < 0.35 * actual_t


def test_photometric_samples_are_the_points_the_view_shows(rng):
    """A survey sparser than the pixels (points about 6 px apart): each sample is a cloud point, valued as the
    view shows it where it projects, which is its own value (no resampling offset); the points behind a nearer
    surface (a square, points 3 px apart) are left out."""
    from scenes import facing_pose, plane_cloud, small_camera

    from roadreg.cloud import PointCloud
    from roadreg.refine.photometric import _shown_points
    from roadreg.render import RenderOptions

    back, front = plane_cloud(rng, 5.0, 4.0, 0.4), plane_cloud(rng, 3.0, 0.6, 0.1)  # front: 1.2 m square, 3 m away
    cloud = PointCloud.from_world(np.concatenate([back.xyz_world, front.xyz_world]),
                                  rgb=np.concatenate([back.rgb, front.rgb]))
    camera, pose = small_camera(), facing_pose()
    view = Renderer(cloud, device="cpu").render(camera, pose)
    rows, cols = np.nonzero(view.valid)
    xyz, values = _shown_points(cloud, view, view.gray, rows, cols, pose.T_cam_from_world, RenderOptions())

    world = cloud.xyz_world
    nearest = np.argmin(((xyz[:, None, :] - world[None, :, :]) ** 2).sum(-1), axis=1)
    assert np.abs(world[nearest] - xyz).max() < 1e-6  # cloud points themselves
    assert np.unique(nearest).size == nearest.size  # each once
    xyz_cam = xyz @ pose.T_cam_from_world[:3, :3].T + pose.T_cam_from_world[:3, 3]
    on_back = xyz_cam[:, 2] > 4.0
    error = np.abs(values - cloud.rgb[nearest, 0] / 255.0)  # gray 0.16 or 0.82
    # a sparse point is its pixels' only point; the square's are blended with their neighbours'
    assert np.mean(error[on_back] < 0.02) > 0.95 and error.max() < 0.15
    # the front square hides |x|, |y| < 0.6 * 5 / 3 = 1.0 m of the back plane
    hidden = on_back & np.all(np.abs(xyz_cam[:, :2]) < 0.9, axis=1)
    assert not hidden.any()
    assert on_back.sum() > 100 and (~on_back).sum() > 20  # both surfaces are sampled
