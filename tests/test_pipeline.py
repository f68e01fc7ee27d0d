"""End to end on synthetic scenes (CPU): register, evaluate, locate, batch with resume, and bad inputs."""
import csv
import io
import json
import shutil

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from roadreg.cli.main import cli
from roadreg.cloud import PointCloud
from roadreg.errors import InputError
from roadreg.evaluate import pose_errors
from roadreg.io import read_camera, read_cloud, read_pose
from roadreg.locate import locate
from roadreg.pipeline import read_manifest
from roadreg.render import Renderer
from roadreg.synth import SynthOptions, make_scene

OPTS = SynthOptions(width=960, height=540, points=600_000)


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene") / "intersection"
    make_scene("intersection", 1, out, OPTS)
    return out


def position_arg(scene_dir) -> str:
    return ",".join(str(v) for v in json.loads((scene_dir / "scene.json").read_text())["rough_position"])


@pytest.fixture(scope="module")
def registered(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("reg")
    r = invoke("register", "--image", scene / "image.png", "--cloud", scene / "cloud.laz", "--camera",
               scene / "camera.json", "--position", position_arg(scene), "--out", out, "--device", "cpu")
    return r, out


def test_register_writes_the_contract_outputs_and_a_good_pose(scene, registered):
    r, out = registered
    assert r.exit_code == 0, r.output
    result = json.loads((out / "result.json").read_text())
    assert result["success"] is True and result["reason"] is None
    T = np.array(result["T_cam_from_world"])
    assert np.allclose(T @ np.array(result["T_world_from_cam"]), np.eye(4), atol=1e-6)  # translations of 1e6 m: float64 rounding
    assert np.allclose(result["camera_centre"], read_pose(out / "result.json").centre_world)
    assert set(result["timings_s"]) >= {"load", "initial_guess", "refine", "total"}
    assert result["inputs"]["position"] == [float(v) for v in position_arg(scene).split(",")]
    assert result["version"].startswith("roadreg ")
    q = result["quality"]
    assert q["stage"] == "refine" and q["initial_inliers"] >= 25 and q["residual_rms_px"] < 2.0
    assert q["refine_rounds"] == 1  # the photometric refinement has one
    e = pose_errors(read_pose(out / "result.json"), read_pose(scene / "gt.json"))
    assert e["rotation_deg"] < 0.6 and e["centre_m"] < 0.2  # measured 0.38 deg, 0.11 m (initial guess ~0.7 deg)
    for name in ("overlay.png", "compare.png"):
        img = cv2.imread(str(out / name))
        assert img.shape[:2] == (540, 960)
    overlay = cv2.imread(str(out / "overlay.png"))
    assert (np.all(overlay == (0, 255, 0), axis=2)).mean() > 0.002  # the cloud's line segments drawn in green


def test_evaluate_prints_pose_and_cone_errors(scene, registered):
    _, out = registered
    r = invoke("evaluate", "--result", out / "result.json", "--gt", scene / "gt.json", "--scene", scene,
               "--json", "--device", "cpu")
    assert r.exit_code == 0, r.output
    e = json.loads(r.output[r.output.index("{"):])
    direct = pose_errors(read_pose(out / "result.json"), read_pose(scene / "gt.json"))
    assert e["rotation_deg"] == pytest.approx(direct["rotation_deg"]) and e["centre_m"] == pytest.approx(direct["centre_m"])
    assert np.linalg.norm(e["centre_xyz_m"]) == pytest.approx(e["centre_m"])
    assert e["cones"]["pairs"] == 15 and e["cones"]["median_pct"] < 2.0  # measured 0.5 %
    text = invoke("evaluate", "--result", out / "result.json", "--gt", scene / "gt.json")
    assert text.exit_code == 0 and "rotation error:" in text.output and "centre error:" in text.output


def test_locate_finds_the_cones_at_the_true_pose(scene):
    """The application: a pixel (a cone's base) -> its 3D point on the ground, within a few cm at the true pose."""
    meta = json.loads((scene / "scene.json").read_text())
    px = np.array([c["pixel"] for c in meta["cones"]])
    world = np.array([c["world"] for c in meta["cones"]])
    renderer = Renderer(read_cloud(scene / "cloud.laz"), device="cpu")
    gt = read_pose(scene / "gt.json")
    found = locate(renderer, read_camera(scene / "camera.json"), gt, px)
    err = np.linalg.norm(np.array([f.xyz_world for f in found]) - world, axis=1)
    assert np.median(err) < 0.05 and err.max() < 0.15  # cm-level range noise of the survey, at 15-30 m
    assert found[0].distance_m == pytest.approx(np.linalg.norm(world[0] - gt.centre_world), abs=0.15)
    r = invoke("locate", "--result", scene / "gt.json", "--cloud", scene / "cloud.laz", "--camera", scene / "camera.json",
               "--pixel", f"{px[0][0]},{px[0][1]}", "--json", "--device", "cpu")
    assert r.exit_code == 0, r.output
    line = json.loads(r.output.strip().splitlines()[-1])
    assert np.linalg.norm(np.array(line["xyz_world"]) - world[0]) < 0.15
    r = invoke("locate", "--result", scene / "gt.json", "--cloud", scene / "cloud.laz", "--camera", scene / "camera.json",
               "--pixel", "5000,10", "--device", "cpu")
    assert r.exit_code == 2 and "outside the 960x540 image" in r.output


def test_register_reports_a_failed_guess_with_exit_1(scene, tmp_path, monkeypatch):
    """A scene the initial guess cannot register (test_initial runs the low-texture preset to its refusal; here
    the guess is made to fail at once): exit 1, a result.json without a pose replacing the old one, an overlay
    of the photo alone."""
    import importlib

    from roadreg.initial import InitialGuess

    reason = "only 7 PnP inliers (need 25)"
    reg_module = importlib.import_module("roadreg.pipeline.register")
    monkeypatch.setattr(reg_module, "initial_guess", lambda *a, **k: InitialGuess(False, reason, None, inliers=7))
    out = tmp_path / "reg"
    out.mkdir()
    (out / "result.json").write_text("old")
    r = invoke("register", "--image", scene / "image.png", "--cloud", scene / "cloud.laz", "--camera",
               scene / "camera.json", "--position", position_arg(scene), "--out", out, "--device", "cpu")
    assert r.exit_code == 1, r.output
    result = json.loads((out / "result.json").read_text())
    assert result["success"] is False and result["T_cam_from_world"] is None and reason in result["reason"]
    assert (out / "overlay.png").exists() and not (out / "compare.png").exists()
    e = invoke("evaluate", "--result", out / "result.json", "--gt", scene / "gt.json")
    assert e.exit_code == 2 and "holds no pose" in e.output


def test_bad_inputs_exit_2_and_write_nothing(scene, tmp_path):
    out = tmp_path / "never"
    base = ["register", "--image", scene / "image.png", "--cloud", scene / "cloud.laz", "--camera", scene / "camera.json",
            "--out", out, "--device", "cpu"]
    cases = [
        (base + ["--position", "1,2"], "three numbers X,Y,Z"),
        (base, "needs --position"),
        ([a if a != scene / "image.png" else tmp_path / "missing.png" for a in base] + ["--position", "0,0,0"], "missing.png: no such file"),
    ]
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((100, 100, 3), np.uint8))
    cases.append(([a if a != scene / "image.png" else small for a in base] + ["--position", "0,0,0"], "image is 100x100 but the camera file says 960x540"))
    for args, message in cases:
        r = invoke(*args)
        assert r.exit_code == 2, r.output
        assert message in r.output and "Traceback" not in r.output
        assert len(r.output.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("photo_shape, position, message", [
    ((100, 100), [0.0, 0.0, 0.0], "image is 100x100 but the camera file says 960x540"),
    ((540, 960, 3), None, r"needs a rough position \(3 finite numbers, world frame\) or an initial pose, got nan"),
    ((540, 960), [1.0, 2.0], r"got \[1.0, 2.0\]"),
    ((540, 960), [1.0, np.inf, 2.0], r"got \[1.0, inf, 2.0\]"),
])
def test_register_names_a_bad_photo_or_position_before_any_work(scene, photo_shape, position, message):
    from roadreg.pipeline import register

    renderer = Renderer(PointCloud.from_world(np.random.default_rng(0).uniform(0, 10, (1000, 3))), device="cpu")
    with pytest.raises(InputError, match=message):
        register(renderer, read_camera(scene / "camera.json"), np.zeros(photo_shape, np.uint8), position)


def test_init_pose_refines_from_a_given_pose(scene, tmp_path):
    from roadreg.io import write_pose

    gt = read_pose(scene / "gt.json")
    start = gt.perturbed(np.array([0.05, -0.04, 0.03, 0.004, -0.006, 0.003]))  # about 0.45 deg and 0.07 m
    write_pose(tmp_path / "start.json", start)
    out = tmp_path / "reg"
    r = invoke("register", "--image", scene / "image.png", "--cloud", scene / "cloud.laz", "--camera", scene / "camera.json",
               "--init-pose", tmp_path / "start.json", "--out", out, "--device", "cpu")
    assert r.exit_code == 0, r.output
    result = json.loads((out / "result.json").read_text())
    assert "initial_guess" not in result["timings_s"] and "initial_inliers" not in result["quality"]
    refined = read_pose(out / "result.json")
    assert result["quality"]["stage"] in ("refine", "given")
    if result["quality"]["stage"] == "refine":  # kept only when its view resembles the photo at least as well
        assert refined.rotation_error_deg(gt) < start.rotation_error_deg(gt) + 0.05


def test_a_12_bit_photo_in_a_16_bit_file_refines_as_well_as_the_8_bit_one(scene, tmp_path):
    """Its values fill 1/16 of the range; read as they are, the local normalisations' contrast floors flattened
    them and the photometric refinement left its basin (stop 34)."""
    from roadreg.io import write_pose

    gt = read_pose(scene / "gt.json")
    start = gt.perturbed(np.array([0.05, -0.04, 0.03, 0.004, -0.006, 0.003]))  # about 0.45 deg and 0.07 m
    write_pose(tmp_path / "start.json", start)
    photo = cv2.imread(str(scene / "image.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(tmp_path / "photo12.png"), photo.astype(np.uint16) * 16)
    out = tmp_path / "reg"
    r = invoke("register", "--image", tmp_path / "photo12.png", "--cloud", scene / "cloud.laz", "--camera",
               scene / "camera.json", "--init-pose", tmp_path / "start.json", "--out", out, "--device", "cpu")
    assert r.exit_code == 0, r.output
    assert json.loads((out / "result.json").read_text())["quality"]["stage"] == "refine"
    e = pose_errors(read_pose(out / "result.json"), gt)
    assert e["rotation_deg"] < 0.05 and e["centre_m"] < 0.02  # 0.011 deg / 0.004 m; the 8-bit photo's 0.007 / 0.003


def test_a_fisheye_camera_registers_from_its_rough_position(scene):
    """The scene's photo resampled into a fisheye camera at the same pose. The initial guess's PnP once took the
    fisheye's k1..k4 for pinhole distortion: here it claimed a pose 0.38 deg / 0.21 m off, on the colour photo
    1.96 deg / 1.37 m (stop 34)."""
    from roadreg.camera import Camera
    from roadreg.pipeline import register

    cam, gt = read_camera(scene / "camera.json"), read_pose(scene / "gt.json")
    f = 0.95 * cam.fx
    fish = Camera(cam.width, cam.height, [[f, 0, cam.cx + 3.2], [0, f, cam.cy - 2.1], [0, 0, 1]],
                  [0.08, -0.02, 0.004, -0.0005], "fisheye")
    uv, _ = cam.project(fish.ray_map().reshape(-1, 3))
    uv = uv.reshape(cam.height, cam.width, 2).astype(np.float32)
    photo = cv2.remap(cv2.imread(str(scene / "image.png"), cv2.IMREAD_GRAYSCALE), uv[..., 0], uv[..., 1],
                      cv2.INTER_LINEAR, borderValue=0)  # a quarter of it lies outside the pinhole photo: black
    position = json.loads((scene / "scene.json").read_text())["rough_position"]
    reg = register(Renderer(read_cloud(scene / "cloud.laz"), device="cpu"), fish, photo, position)
    assert reg.success, reg.reason
    e = pose_errors(reg.pose, gt)
    assert e["rotation_deg"] < 0.1 and e["centre_m"] < 0.05  # 0.023 deg / 0.007 m; with the old PnP 0.38 / 0.21


def test_batch_registers_three_cameras_once_and_resumes(scene, tmp_path):
    pos = [float(v) for v in position_arg(scene).split(",")]
    shutil.copy(scene / "image.png", tmp_path / "a.png")
    cams = [{"name": "cam-a", "image": "a.png", "camera": str(scene / "camera.json"), "position": pos},
            {"name": "cam-b", "image": str(scene / "image.png"), "camera": str(scene / "camera.json"),
             "init_pose": str(scene / "gt.json")},
            {"name": "cam-c", "image": "missing.png", "camera": str(scene / "camera.json"), "position": pos}]
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps({"cloud": str(scene / "cloud.laz"), "cameras": cams}))
    out = tmp_path / "out"
    r = invoke("batch", manifest, "--out", out, "--device", "cpu", "--no-refine")
    assert r.exit_code == 1, r.output  # cam-c has no image
    rows = (out / "summary.csv").read_text().splitlines()
    assert len(rows) == 4 and "cam-c,bad input" in rows[3] and "missing.png: no such file" in rows[3]
    table = {row["name"]: row for row in csv.DictReader(io.StringIO("\n".join(rows)))}
    # the given pose is the truth: its view stands out from the photo shifted 12 px (RegisterOptions' margin 0.05)
    assert float(table["cam-b"]["similarity_margin"]) > 0.05 and table["cam-c"]["similarity_margin"] == ""
    # and no other camera position along the ground fits its photo as well (RegisterOptions' gap 0.02)
    assert float(table["cam-b"]["ground_gap"]) > 0.02 and table["cam-c"]["ground_gap"] == ""
    a, b = (json.loads((out / n / "result.json").read_text()) for n in ("cam-a", "cam-b"))
    assert a["success"] and b["success"]
    truth = read_pose(scene / "gt.json")
    assert pose_errors(read_pose(out / "cam-a" / "result.json"), truth)["rotation_deg"] < 2.0  # the initial guess
    assert np.allclose(b["T_cam_from_world"], truth.T_cam_from_world)  # given and not refined: kept as given
    # resume: cam-a and cam-b are done; an interrupted cam-b (no result.json) is redone
    mtime = (out / "cam-a" / "result.json").stat().st_mtime_ns
    (out / "cam-b" / "result.json").unlink()
    r = invoke("batch", manifest, "--out", out, "--device", "cpu", "--no-refine")
    assert "done earlier" in r.output and (out / "cam-a" / "result.json").stat().st_mtime_ns == mtime
    assert json.loads((out / "cam-b" / "result.json").read_text())["T_cam_from_world"] == b["T_cam_from_world"]


def test_manifest_errors_name_the_camera(tmp_path):
    bad = tmp_path / "m.json"
    bad.write_text(json.dumps({"cloud": "c.laz", "cameras": [{"name": "x", "image": "i.png", "camera": "c.json"}]}))
    with pytest.raises(Exception, match="camera 'x': give 'position' or 'init_pose'"):
        read_manifest(bad)
    bad.write_text(json.dumps({"cloud": "c.laz", "cameras": [{"name": "../up", "image": "i", "camera": "c", "position": [0, 0, 0]}]}))
    r = invoke("batch", bad, "--out", tmp_path / "o")
    assert r.exit_code == 2 and "unique folder name" in r.output


def test_demo_registers_a_synthetic_scene_end_to_end(tmp_path, monkeypatch):
    import roadreg.demo

    monkeypatch.setattr(roadreg.demo, "DEMO_SCENE", SynthOptions(width=640, height=360, points=300_000))  # a third of the time
    r = invoke("demo", "--out", tmp_path, "--device", "cpu")
    assert r.exit_code == 0, r.output
    assert "intersection seed 1: registered" in r.output and "pose error:" in r.output
    summary = json.loads((tmp_path / "evaluation.json").read_text())
    assert summary["errors"]["rotation_deg"] < 0.5 and summary["errors"]["centre_m"] < 0.2  # measured 0.13 deg, 0.04 m
    assert summary["errors"]["cones"]["median_pct"] < 2.0
    for name in ("result.json", "overlay.png", "compare.png"):
        assert (tmp_path / "registration" / name).stat().st_size > 100


def test_geometry_only_clouds_are_refined_by_pooled_views(scene, monkeypatch):
    """Without colour or intensity the views are shaded from geometry: registration refines with
    shaded_method (pooled views by default, whatever refine.method says), and claims no pose when they fail;
    with None it reports the initial pose unrefined."""
    import dataclasses
    import importlib

    from roadreg.initial import InitialGuess
    from roadreg.io.images import read_image, to_gray_float
    from roadreg.pipeline import RegisterOptions, register
    from roadreg.refine import RefineOptions

    cloud = dataclasses.replace(read_cloud(scene / "cloud.laz"), rgb=None, intensity=None)
    camera = read_camera(scene / "camera.json")
    truth = read_pose(scene / "gt.json")
    start = truth.perturbed(np.r_[0.05, 0.0, 0.0, np.radians(0.3), 0.0, 0.0])
    reg_module = importlib.import_module("roadreg.pipeline.register")  # the module, not the function it exports
    monkeypatch.setattr(reg_module, "initial_guess", lambda *a, **k: InitialGuess(True, None, start, inliers=80))
    methods = []
    real_refine = reg_module.refine
    monkeypatch.setattr(reg_module, "refine", lambda *a: methods.append(a[-1].method) or real_refine(*a))
    renderer = Renderer(cloud, device="cpu")
    photo = to_gray_float(read_image(scene / "image.png"))
    fast = RefineOptions(views=2, work_side=640)
    out = register(renderer, camera, photo, truth.centre_world, RegisterOptions(refine=fast))
    assert out.refinement is not None and methods == ["views"]
    # the synthetic photo's painted ground and the shaded views share few keypoints (24 PnP inliers): the pooled
    # views cannot confirm the initial pose, so none is claimed
    assert not out.success and out.pose is None and out.initial is not None
    assert out.reason.startswith("the pooled views cannot confirm the initial pose: pooled views: only")
    kept = register(renderer, camera, photo, truth.centre_world, RegisterOptions(refine=fast, shaded_method=None))
    assert kept.success and kept.stage == "initial" and kept.refinement is None and "skipped" in kept.note
    assert np.allclose(kept.pose.T_cam_from_world, start.T_cam_from_world) and methods == ["views"]
    cheap = RefineOptions(work_side=640, photometric_levels=((0.5, 1.0),), photometric_wide_start=())
    forced = register(renderer, camera, photo, truth.centre_world, RegisterOptions(refine=cheap, shaded_method="photometric"))
    assert forced.success and forced.refinement is not None and methods == ["views", "photometric"]
    with pytest.raises(InputError, match="shaded_method"):
        RegisterOptions(shaded_method="sam")


def test_pooled_views_that_fail_refuse_the_initial_pose(scene, monkeypatch):
    """Pooled views that never settle speak against the initial pose, and too few matches leave it unconfirmed:
    either way the registration fails with their reason, no pose claimed. A local method that runs away leaves
    the verified initial pose reported. The pooled views' pose needs no comparison with the start's view, so
    only the pose reported is rendered for its similarity."""
    import dataclasses
    import importlib

    from roadreg.initial import InitialGuess
    from roadreg.pipeline import RegisterOptions, register
    from roadreg.pipeline.register import _SimilarityCheck
    from roadreg.refine import Refinement

    cloud = dataclasses.replace(read_cloud(scene / "cloud.laz"), rgb=None, intensity=None)
    camera = read_camera(scene / "camera.json")
    truth = read_pose(scene / "gt.json")
    settled = truth.perturbed(np.r_[0.02, 0.0, 0.0, np.radians(0.1), 0.0, 0.0])
    reg_module = importlib.import_module("roadreg.pipeline.register")
    monkeypatch.setattr(reg_module, "initial_guess", lambda *a, **k: InitialGuess(True, None, truth, inliers=80))
    checked = []  # the poses whose views registration scores
    real_call = _SimilarityCheck.__call__

    def counting_call(self, pose, render_options):
        checked.append(pose)
        return real_call(self, pose, render_options)

    monkeypatch.setattr(_SimilarityCheck, "__call__", counting_call)
    far = "pooled views, round 3: the pose does not settle: the round moved it 4.2 deg / 0.90 m"
    few = "pooled views: only 20 PnP inliers of 300 matches (need 100)"
    away = "photometric: the refined pose is 6.6 deg / 1.53 m from the start (allowed 5.0 deg / 2.0 m)"
    outcomes = {"far": Refinement(False, far, None, left_start=True, rounds=3),
                "few": Refinement(False, few, None), "away": Refinement(False, away, None, left_start=True),
                "settled": Refinement(True, None, settled, rounds=2)}
    renderer = Renderer(cloud, device="cpu")
    photo = np.full((camera.height, camera.width), 0.5, np.float32)
    for kind, shaded_method, reason, scored in (
            ("far", "views", f"the pooled views contradict the initial pose: {far}", []),
            ("few", "views", f"the pooled views cannot confirm the initial pose: {few}", []),
            ("away", "photometric", None, [truth]),
            ("settled", "views", None, [settled])):
        monkeypatch.setattr(reg_module, "refine", lambda *a, kind=kind: outcomes[kind])
        checked.clear()
        out = register(renderer, camera, photo, truth.centre_world, RegisterOptions(shaded_method=shaded_method))
        assert out.success == (reason is None), (kind, out.reason)
        assert checked == scored, kind
        if kind == "away":
            assert out.stage == "initial" and np.allclose(out.pose.T_cam_from_world, truth.T_cam_from_world)
            assert away in out.note
        elif kind == "settled":
            assert out.stage == "refine" and out.pose is settled and out.quality()["refine_rounds"] == 2
            # a geometry-only cloud: its pose is verified by the pooled views' PnP, not by the margin (which this
            # flat photo would fail)
            assert out.similarity_margin is None and "similarity_margin" not in out.quality()
        else:
            assert out.pose is None and out.reason == reason
            assert out.initial is not None and out.refinement is outcomes[kind]


def test_the_refined_pose_is_kept_on_the_checks_own_score(scene, monkeypatch):
    """For a camera without distortion registration reuses the photometric refinement's similarity of its pose
    instead of rendering it again: that score must be exactly what the check computes."""
    from roadreg.io.images import read_image, to_gray_float
    from roadreg.pipeline import RegisterOptions, register
    from roadreg.pipeline.register import _SimilarityCheck

    raw_camera = read_camera(scene / "camera.json")
    raw_photo = to_gray_float(read_image(scene / "image.png"))
    photo, camera = raw_camera.undistort_image(raw_photo)
    assert raw_camera.is_distorted and not camera.is_distorted
    truth = read_pose(scene / "gt.json")
    renderer = Renderer(read_cloud(scene / "cloud.laz"), device="cpu")
    opts = RegisterOptions()
    start = truth.perturbed(np.r_[0.05, 0.0, 0.0, np.radians(0.3), 0.0, 0.0])
    checked = []
    real_call = _SimilarityCheck.__call__

    def counting_call(self, pose, render_options):
        checked.append(pose)
        return real_call(self, pose, render_options)

    monkeypatch.setattr(_SimilarityCheck, "__call__", counting_call)
    out = register(renderer, camera, photo, None, opts, init_pose=start)
    assert out.success and out.stage == "refine" and out.pose.rotation_error_deg(truth) < 0.1
    assert len(checked) == 1  # the start only: the refined pose's score came with the refinement
    check = _SimilarityCheck(renderer, camera, photo, opts.refine.work_side)
    assert out.similarity == out.refinement.similarity == check(out.pose, opts.initial.render)
    assert out.similarity > check(start, opts.initial.render)
    checked.clear()
    distorted = register(renderer, raw_camera, raw_photo, None, opts, init_pose=start)
    assert distorted.success and len(checked) == 2  # the raw photo is not the refinement's view: checked afresh


def test_a_pose_whose_view_does_not_stand_out_is_refused(scene, monkeypatch):
    """A cloud with colour: the pose claimed must score clearly above the photo shifted 12 px up, down, left or
    right. The scene's own photo singles its pose out; the same photo upside down resembles the view nowhere,
    so no pose is claimed, and the reason says why. The margin reuses the view the similarity was scored on."""
    import importlib

    from roadreg.initial import InitialGuess
    from roadreg.io.images import read_image, to_gray_float
    from roadreg.pipeline import RegisterOptions, register
    from roadreg.pipeline.register import _SimilarityCheck
    from roadreg.similarity import local_ncc_shifted

    camera = read_camera(scene / "camera.json")
    photo = to_gray_float(read_image(scene / "image.png"))
    truth = read_pose(scene / "gt.json")
    renderer = Renderer(read_cloud(scene / "cloud.laz"), device="cpu")
    reg_module = importlib.import_module("roadreg.pipeline.register")
    monkeypatch.setattr(reg_module, "initial_guess", lambda *a, **k: InitialGuess(True, None, truth, inliers=80))
    renders = []
    real_render = Renderer.render

    def counting_render(self, *args, **kwargs):
        renders.append(args[1])
        return real_render(self, *args, **kwargs)

    monkeypatch.setattr(Renderer, "render", counting_render)
    opts = RegisterOptions(do_refine=False)
    out = register(renderer, camera, photo, truth.centre_world, opts)
    assert out.success and out.stage == "initial" and renders == [truth]  # one view for the score and the margin
    assert out.similarity_margin > 0.1 and out.quality()["similarity_margin"] == round(out.similarity_margin, 4)
    check = _SimilarityCheck(renderer, camera, photo, opts.refine.work_side)
    view = real_render(renderer, check.camera, truth, opts.initial.render)
    scores = local_ncc_shifted(view.gray, check.photo, view.valid, [(0, 0), (-12, 0), (12, 0), (0, -12), (0, 12)])
    assert out.similarity == pytest.approx(scores[0], abs=1e-9)
    assert out.similarity_margin == pytest.approx(scores[0] - scores[1:].max(), abs=1e-9)

    wrong = register(renderer, camera, np.ascontiguousarray(photo[::-1]), truth.centre_world, opts)
    assert not wrong.success and wrong.pose is None
    assert wrong.similarity_margin < 0.05 and wrong.initial is not None
    assert wrong.reason.startswith("the initial pose does not stand out") and "need 0.05" in wrong.reason
    # without the margin the ground scan still finds the upside-down photo fitting no better here than elsewhere
    scanned = register(renderer, camera, np.ascontiguousarray(photo[::-1]), truth.centre_world,
                       RegisterOptions(do_refine=False, min_similarity_margin=None))
    assert not scanned.success and scanned.ground_gap < 0.02 and "not the only fit" in scanned.reason
    untested = register(renderer, camera, np.ascontiguousarray(photo[::-1]), truth.centre_world,
                        RegisterOptions(do_refine=False, min_similarity_margin=None, min_ground_gap=None))
    assert untested.success and untested.similarity_margin is None and "similarity_margin" not in untested.quality()
    assert "ground_gap" not in untested.quality()


def test_the_cli_refuses_a_pose_below_the_margin_asked_for(scene, tmp_path):
    """register --min-margin: the true pose, given and not refined, stands out by its margin; asked for more than
    that, registration claims no pose, says why and exits 1; -2 never refuses."""
    args = ["register", "--image", scene / "image.png", "--cloud", scene / "cloud.laz", "--camera",
            scene / "camera.json", "--init-pose", scene / "gt.json", "--no-refine", "--device", "cpu"]
    r = invoke(*args, "--out", tmp_path / "a")
    assert r.exit_code == 0 and "over the photo shifted" in r.output, r.output
    margin = json.loads((tmp_path / "a" / "result.json").read_text())["quality"]["similarity_margin"]
    assert margin > 0.05
    r = invoke(*args, "--out", tmp_path / "b", "--min-margin", margin + 0.01)
    assert r.exit_code == 1 and "the given pose does not stand out" in r.output, r.output
    refused = json.loads((tmp_path / "b" / "result.json").read_text())
    assert not refused["success"] and refused.get("T_cam_from_world") is None
    assert refused["quality"]["similarity_margin"] == margin
