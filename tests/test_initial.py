"""Initial guess: PnP and up-axis detection on exact synthetic data, then whole guesses on synthetic scenes."""
import threading

import numpy as np
import pytest

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.errors import InputError
from roadreg.initial import InitialGuessOptions, detect_up, initial_guess
from roadreg.initial.pnp import solve_pnp
from roadreg.io.images import to_gray_float
from roadreg.pose import Pose
from roadreg.render import Renderer
from roadreg.synth import SynthOptions, generate_scene

ORIGIN = np.array([445123.0, 4421456.0, 37.0])


@pytest.mark.parametrize("camera", [
    Camera(1280, 720, [[900.0, 0, 640.2], [0, 901.0, 359.6], [0, 0, 1]], [-0.12, 0.03, 0.0005, -0.0004, 0.0]),
    # OpenCV's PnP solvers know no fisheye model: given its k1..k4 as pinhole distortion they missed by 2 deg
    Camera(1280, 720, [[700.0, 0, 643.2], [0, 701.0, 357.9], [0, 0, 1]], [0.08, -0.02, 0.004, -0.0005], "fisheye"),
], ids=["pinhole", "fisheye"])
def test_pnp_recovers_a_pose_through_outliers_at_utm_coordinates(rng, camera):
    truth = Pose.from_heading(ORIGIN + [3.0, -2.0, 8.0], 37.0, 18.0, 0.4)
    # points 5-60 m in front of the camera, seen in the image
    uv = rng.uniform([0, 0], [1280, 720], (300, 2))
    depth = rng.uniform(5.0, 60.0, 300)
    rays = camera.unproject(uv)
    xyz_world = (rays * (depth / rays[:, 2])[:, None] - truth.t) @ truth.R
    noisy = uv + rng.normal(0, 0.5, uv.shape)
    outliers = rng.random(300) < 0.4
    noisy[outliers] = rng.uniform([0, 0], [1280, 720], (outliers.sum(), 2))
    res = solve_pnp(noisy, xyz_world, camera, ORIGIN, threshold_px=3.0)
    assert res.success
    assert res.pose.rotation_error_deg(truth) < 0.05 and res.pose.centre_error_m(truth) < 0.05
    assert abs(res.inliers - (~outliers).sum()) <= 0.05 * (~outliers).sum() + 5
    assert res.rmse_px < 1.0 and res.spread > 0.5


def test_pnp_runs_average_the_consenting_poses_deterministically(rng, monkeypatch):
    camera = Camera(1280, 720, [[900.0, 0, 640.2], [0, 901.0, 359.6], [0, 0, 1]])
    truth = Pose.from_heading(ORIGIN + [3.0, -2.0, 8.0], 37.0, 18.0, 0.4)
    uv = rng.uniform([0, 0], [1280, 720], (400, 2))
    rays = camera.unproject(uv)
    xyz_world = (rays * (rng.uniform(5.0, 60.0, 400) / rays[:, 2])[:, None] - truth.t) @ truth.R
    noisy = uv + rng.normal(0, 1.5, uv.shape)
    outliers = rng.random(400) < 0.5
    noisy[outliers] = rng.uniform([0, 0], [1280, 720], (outliers.sum(), 2))
    one = solve_pnp(noisy, xyz_world, camera, ORIGIN, 6.0)
    six = solve_pnp(noisy, xyz_world, camera, ORIGIN, 6.0, runs=6)
    again = solve_pnp(noisy, xyz_world, camera, ORIGIN, 6.0, runs=6)
    assert six.success and np.array_equal(six.pose.T_cam_from_world, again.pose.T_cam_from_world)
    assert six.pose.rotation_error_deg(truth) < 0.1 and six.pose.centre_error_m(truth) < 0.1
    # the statistics are those of the averaged pose
    proj, _ = camera.project((xyz_world - ORIGIN) @ six.pose.R.T + six.pose.t + six.pose.R @ ORIGIN)
    err = np.linalg.norm(proj - noisy, axis=1)
    assert six.inliers == int((err < 6.0).sum())
    assert np.isclose(six.rmse_px, np.sqrt(np.mean(err[err < 6.0] ** 2)))
    assert abs(six.inliers - one.inliers) <= 0.05 * one.inliers
    # the runs go in threads; one after another they give the same pose to the bit
    monkeypatch.setattr("roadreg.initial.pnp.os.cpu_count", lambda: 1)
    in_turn = solve_pnp(noisy, xyz_world, camera, ORIGIN, 6.0, runs=6)
    assert np.array_equal(six.pose.T_cam_from_world, in_turn.pose.T_cam_from_world)


def test_pnp_fails_with_too_few_points():
    res = solve_pnp(np.zeros((4, 2)), np.zeros((4, 3)), Camera(64, 48, [[50.0, 0, 32], [0, 50, 24], [0, 0, 1]]),
                    np.zeros(3), 3.0)
    assert not res.success and "PnP needs 6" in res.reason and res.pose is None


def test_detect_up_finds_a_tilted_ground(rng):
    normal = np.array([np.sin(np.radians(4.0)), 0.0, np.cos(np.radians(4.0))])
    e1 = np.cross(normal, [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    ab = rng.uniform(-25, 25, (40_000, 2))
    ground = ab[:, :1] * e1 + ab[:, 1:] * e2 + rng.normal(0, 0.02, (40_000, 1)) * normal
    clutter = rng.uniform([-25, -25, 0], [25, 25, 10], (8_000, 3))  # walls, trees, cars
    cloud = PointCloud.from_world(np.concatenate([ground, clutter]) + ORIGIN)
    up = detect_up(cloud, ORIGIN + 6.0 * normal)
    assert np.degrees(np.arccos(np.clip(up @ normal, -1, 1))) < 0.5
    with pytest.raises(InputError, match="cannot find the ground"):
        detect_up(cloud, ORIGIN + [500.0, 0, 0])


@pytest.fixture(scope="module")
def scene_guess():
    scenes = {}  # (preset, seed) -> (scene, renderer, photo): each generated once for the module's tests
    guesses = {}  # (preset, seed, options) -> the guess: each run once, since every view's work is deterministic

    def run(preset: str, seed: int, opts: InitialGuessOptions = InitialGuessOptions()):
        if (preset, seed) not in scenes:
            s = generate_scene(preset, seed, SynthOptions(width=960, height=540, points=600_000))
            scenes[preset, seed] = s, Renderer(s.cloud, device="cpu"), to_gray_float(s.image_bgr)
        s, renderer, photo = scenes[preset, seed]
        if (preset, seed, opts) not in guesses:
            guesses[preset, seed, opts] = initial_guess(renderer, s.camera, photo, s.rough_position_world, opts)
        return s, guesses[preset, seed, opts]
    return run


@pytest.mark.parametrize("preset", ["intersection", "straight-road"])
def test_initial_guess_on_synthetic_scenes(scene_guess, preset):
    s, g = scene_guess(preset, 1)
    assert g.success, g.reason
    assert g.pose.rotation_error_deg(s.pose) < 2.0 and g.pose.centre_error_m(s.pose) < 1.0
    assert g.inliers >= 25 and g.reason is None


def test_early_stop_skips_views_without_changing_the_answer(scene_guess):
    s, fast = scene_guess("intersection", 1)
    _, full = scene_guess("intersection", 1, InitialGuessOptions(early_stop_inliers=0))
    assert full.success and fast.success
    assert fast.tried < full.tried - 4  # all 16 first-pass views without early stop
    assert fast.pose.rotation_error_deg(full.pose) < 0.5 and fast.pose.centre_error_m(full.pose) < 0.2


def test_views_in_threads_give_the_answer_of_one_at_a_time(scene_guess):
    # every view's render, network and PnP are deterministic, so only the order of work changes; the default
    # runs as many views at once as the machine has cores (2 on CI), and its guess is the one tested above
    _, one = scene_guess("straight-road", 1, InitialGuessOptions(threads=1))
    _, pooled = scene_guess("straight-road", 1)
    assert one.success and pooled.success
    np.testing.assert_array_equal(one.pose.T_cam_from_world, pooled.pose.T_cam_from_world)
    assert (one.inliers, one.similarity, one.strategy) == (pooled.inliers, pooled.similarity, pooled.strategy)
    assert one.tried <= pooled.tried <= one.tried + 3  # at most the views running beside the accepted one


def test_an_error_in_one_view_stops_the_sweep_without_waiting_for_the_rest(monkeypatch):
    s = generate_scene("intersection", 1, SynthOptions(width=320, height=180, points=50_000))
    renderer = Renderer(s.cloud, device="cpu")
    calls = []
    real_render = renderer.render

    def failing_render(camera, pose, options=None):
        calls.append(pose)
        if len(calls) == 2:
            raise RuntimeError("render failed")
        return real_render(camera, pose, options)

    monkeypatch.setattr(renderer, "render", failing_render)
    with pytest.raises(RuntimeError, match="render failed"):
        initial_guess(renderer, s.camera, to_gray_float(s.image_bgr), s.rough_position_world,
                      InitialGuessOptions(threads=2, early_stop_inliers=0))
    # the failing view, the other worker's and at most one that worker started after finishing its first
    # before the failure; the failure cancels every later view at once, not when its turn in the order comes
    assert len(calls) <= 3


def test_views_running_when_the_sweep_settles_stop_before_their_matching():
    from concurrent.futures import ThreadPoolExecutor

    from roadreg.initial.search import _Context

    s = generate_scene("intersection", 1, SynthOptions(width=320, height=180, points=50_000))
    renderer = Renderer(s.cloud, device="cpu")
    accepted, renders = threading.Event(), []
    real_render = renderer.render

    def render(camera, pose, options=None):
        renders.append(pose)
        if len(renders) > 1:  # the later views render until the first has been accepted
            assert accepted.wait(60)
        return real_render(camera, pose, options)

    renderer.render = render
    hypotheses = [(Pose.from_heading(s.rough_position_world, yaw, 15.0), f"yaw {yaw}") for yaw in (0.0, 90.0, 180.0)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        ctx = _Context(renderer, s.camera, to_gray_float(s.image_bgr), InitialGuessOptions(), pool)
        out = ctx.evaluate_all(hypotheses, stop=lambda c: accepted.set() or True)
    assert [c.source for c in out] == ["yaw 0.0"]
    # the other worker's view, and perhaps one the first worker began before the acceptance, rendered, not matched
    assert 2 <= len(renders) <= 3 and ctx.tried == 1


def test_low_texture_fails_with_a_reason(scene_guess):
    _, g = scene_guess("low-texture", 1)
    assert not g.success and g.pose is None
    assert isinstance(g.reason, str) and len(g.reason) > 10


def test_options_are_checked():
    with pytest.raises(InputError, match="unknown up axis"):
        InitialGuessOptions(up="y")
    with pytest.raises(InputError, match="min_inliers"):
        InitialGuessOptions(min_inliers=3)
    with pytest.raises(InputError, match="threads"):
        InitialGuessOptions(threads=0)
    with pytest.raises(InputError, match="view_step_fov"):
        InitialGuessOptions(view_step_fov=0.0)
    with pytest.raises(InputError, match="pitch_span_deg"):
        InitialGuessOptions(pitch_span_deg=(30.0, 10.0))


@pytest.mark.parametrize("width, height, fx, yaws, pitches", [
    (1280, 720, 770.0, 8, (10.0, 22.0)),  # 79 x 50 deg: the default sweep
    (1280, 720, 1232.0, 8, (10.0, 22.0)),  # 55 deg, the synthetic suite's narrowest camera
    (1280, 720, 2300.0, 14, (10.0, 22.0)),  # zoomed to 31 x 18 deg: views 25.7 deg apart, 0.83 of its width
    (640, 360, 2300.0, 27, (7.75, 15.25, 22.75, 30.25)),  # 16 x 9 deg: pitches 7.5 deg apart over 4-34 deg
])
def test_narrow_cameras_get_views_close_enough_to_overlap(width, height, fx, yaws, pitches):
    from roadreg.initial.search import view_angles

    camera = Camera(width, height, [[fx, 0, width / 2], [0, fx, height / 2], [0, 0, 1]])
    got_yaws, got_pitches = view_angles(camera, InitialGuessOptions(view_step_fov=0.85))
    assert len(got_yaws) == yaws and np.allclose(np.diff(got_yaws), 360.0 / yaws) and got_yaws[0] == 0.0
    assert np.allclose(got_pitches, pitches)
    hfov = 2 * np.degrees(np.arctan(width / 2 / fx))
    assert 360.0 / yaws <= max(45.0, 0.85 * hfov) + 1e-9
    assert np.array_equal(view_angles(camera, InitialGuessOptions())[0], got_yaws)  # the default
    fixed_yaws, fixed_pitches = view_angles(camera, InitialGuessOptions(view_step_fov=None))
    assert len(fixed_yaws) == 8 and fixed_pitches == (10.0, 22.0)


def test_verification_thresholds_name_what_failed():
    from roadreg.initial.pnp import PnPResult
    from roadreg.initial.search import Candidate, _verdict

    opts = InitialGuessOptions()
    pose = Pose.from_heading(ORIGIN, 0.0, 10.0)
    good = PnPResult(True, None, pose, inliers=80, spread=0.4, rmse_px=1.5, matches=200)
    assert _verdict(Candidate(good, 0.3, "x"), opts, shaded=False, agreeing=1) is None
    assert "resemble" in _verdict(Candidate(good, 0.05, "x"), opts, shaded=False, agreeing=5)
    # geometry-only clouds: the NCC of shaded views is not evidence, other views leading to the pose are
    assert _verdict(Candidate(good, 0.0, "x"), opts, shaded=True, agreeing=2) is None
    assert "only 1 of the views" in _verdict(Candidate(good, 0.3, "x"), opts, shaded=True, agreeing=1)
    few = PnPResult(True, None, pose, inliers=20, spread=0.4, rmse_px=1.5, matches=200)
    assert "20 PnP inliers" in _verdict(Candidate(few, 0.3, "x"), opts, shaded=False, agreeing=1)
    bunched = PnPResult(True, None, pose, inliers=80, spread=0.1, rmse_px=1.5, matches=200)
    assert "cover 10.0%" in _verdict(Candidate(bunched, 0.3, "x"), opts, shaded=True, agreeing=5)


def test_agreement_counts_the_hypotheses_near_a_pose():
    from roadreg.initial.pnp import PnPResult
    from roadreg.initial.search import Candidate, _agreeing

    pose = Pose.from_heading(ORIGIN, 30.0, 10.0)
    near = [Pose.from_heading(ORIGIN + [0.5, 0.0, 0.0], 33.0, 8.0), Pose.from_heading(ORIGIN, 26.0, 11.0)]
    far = [Pose.from_heading(ORIGIN, 40.0, 10.0), Pose.from_heading(ORIGIN + [2.5, 0.0, 0.0], 30.0, 10.0)]
    hyps = [Candidate(PnPResult(True, None, p, inliers=30), 0.0, "") for p in near + far]
    assert _agreeing(pose, hyps) == 2  # 3.6 deg / 0.5 m and 4.1 deg in; 10 deg and 2.5 m out


def test_pooling_takes_the_pairs_of_the_hypotheses_near_the_chosen_pose(rng):
    """Geometry-only clouds: the chosen pose is re-solved on its pairs and those of the hypotheses within
    2 deg / 1 m of it; a hypothesis further off, with more pairs consistent with its own pose, is left out."""
    from types import SimpleNamespace

    from roadreg.initial.search import Candidate, _Context

    camera = Camera(640, 480, [[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    truth = Pose.from_heading(ORIGIN, 30.0, 12.0)
    far_pose = Pose.from_heading(ORIGIN + [0.3, 0.0, 0.0], 34.5, 12.0)

    def hypothesis(pose: Pose, n: int, noise_px: float) -> Candidate:
        """n pairs consistent with `pose`, plus as many random ones; its own PnP solved on them."""
        uv = rng.uniform([0, 0], [640, 480], (n, 2))
        rays = camera.unproject(uv)
        xyz = (rays * (rng.uniform(8.0, 60.0, n) / rays[:, 2])[:, None] - pose.t) @ pose.R
        uv = np.concatenate([uv + rng.normal(0, noise_px, uv.shape), rng.uniform([0, 0], [640, 480], (n, 2))])
        xyz = np.concatenate([xyz, xyz[rng.permutation(n)]])
        return Candidate(solve_pnp(uv, xyz, camera, ORIGIN, 4.0), 0.0, "h", uv, xyz)

    best = hypothesis(truth, 20, 2.5)
    near = [hypothesis(truth, 40, 1.5) for _ in range(2)]
    far = hypothesis(far_pose, 150, 1.0)
    assert best.pnp.success and far.pnp.pose.rotation_error_deg(best.pnp.pose) > 4.0
    ctx = SimpleNamespace(camera=camera, renderer=SimpleNamespace(cloud=SimpleNamespace(origin=ORIGIN)),
                          opts=InitialGuessOptions(), scored=lambda c: c)
    pooled = _Context.pooled(ctx, best, near + [far])
    # best and the two near ones: 100 true pairs, of which 2.5 and 1.5 px noise puts a few past the 4 px threshold
    assert pooled.pnp.inliers >= 85 and pooled.uv_px.shape[0] == 40 + 2 * 80
    assert pooled.pnp.pose.rotation_error_deg(truth) < best.pnp.pose.rotation_error_deg(truth) + 0.02
    assert pooled.pnp.pose.rotation_error_deg(truth) < 0.1 and pooled.pnp.pose.centre_error_m(truth) < 0.05
    alone = _Context.pooled(ctx, best, [far])  # nothing near: the chosen candidate as it was
    assert alone is best


def test_finer_yaws_lie_halfway_around_the_best_supported_views():
    from roadreg.initial.pnp import PnPResult
    from roadreg.initial.search import Candidate, _finer

    opts = InitialGuessOptions(yaws=8, pitches_deg=(10.0, 22.0), candidates=2)
    yaws = np.arange(8) * 45.0
    inliers = np.zeros(16, int)
    inliers[[2 * 3 + 1, 2 * 7]] = [40, 30]  # yaw 135 (pitch 22) best, then yaw 315 (pitch 10)
    cands = [Candidate(PnPResult(True, None, None, inliers=int(n), spread=0.3, rmse_px=1.0, matches=50), 0.0, "")
             for n in inliers]
    hyps = _finer(cands, yaws, opts.pitches_deg, ORIGIN, np.array([0.0, 0.0, 1.0]), opts)
    got = sorted({round(p.heading(np.array([0.0, 0.0, 1.0]))[0] % 360.0, 3) for p, _ in hyps})
    assert got == [112.5, 157.5, 292.5, 337.5]
    assert len(hyps) == 4 * 2  # every pitch at each new yaw
