import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from roadreg import __version__
from roadreg.cli.main import cli
from roadreg.cloud import PointCloud
from roadreg.io import read_cloud, write_cloud


def test_version_and_help():
    r = CliRunner().invoke(cli, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"roadreg {__version__}"
    r = CliRunner().invoke(cli, ["--help"])
    assert r.exit_code == 0 and "info" in r.output


def test_info_prints_statistics(tmp_path, rng):
    xyz = np.array([692571.93, 5339110.80, 10.0]) + np.concatenate(
        [rng.uniform(0, 10, size=(1000, 2)), np.zeros((1000, 1))], axis=1)
    write_cloud(tmp_path / "c.laz", PointCloud.from_world(xyz, rgb=rng.integers(0, 256, (1000, 3), dtype=np.uint8)))
    r = CliRunner().invoke(cli, ["info", str(tmp_path / "c.laz")])
    assert r.exit_code == 0, r.output
    assert "points:     1000" in r.output and "x y z rgb" in r.output and "692571.9" in r.output
    r = CliRunner().invoke(cli, ["info", "--json", str(tmp_path / "c.laz")])
    stats = json.loads(r.output)
    # 10 points/m^2 over 100 m^2; the patch straddles up to 121 one-metre cells, partly filled at its edges.
    assert stats["points"] == 1000 and 1000 / 121 <= stats["density_per_m2"] <= 10.0


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "bad.ply").write_text("not a ply")
    r = CliRunner().invoke(cli, ["info", str(tmp_path / "bad.ply")])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "bad.ply: wrong magic" in lines[0] and "Traceback" not in r.output


def test_a_truncated_laz_is_one_line_on_stderr(tmp_path, rng):
    path = tmp_path / "cut.laz"
    write_cloud(path, PointCloud.from_world(rng.uniform(0, 10, size=(20_000, 3)), intensity=np.ones(20_000, np.float32)))
    path.write_bytes(path.read_bytes()[:5000])
    r = subprocess.run([sys.executable, "-m", "roadreg.cli", "info", str(path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"roadreg: error: {path}: file is truncated or corrupt after 0 of 20000 "
                                             "points (IoError: failed to fill whole buffer)"]


def test_usage_error_is_exit_2():
    assert CliRunner().invoke(cli, ["info"]).exit_code == 2
    assert CliRunner().invoke(cli, ["nonsense"]).exit_code == 2


@pytest.mark.parametrize("args, message", [
    (["nonsense"], "No such command 'nonsense'. (see roadreg --help)"),
    (["info", "."], "Invalid value for 'CLOUD': File '.' is a directory. (see roadreg info --help)"),
    (["render", "--cloud", "c.laz"], "Missing option '--camera'. (see roadreg render --help)"),
])
def test_usage_errors_are_one_line_naming_the_option(args, message):
    r = subprocess.run([sys.executable, "-m", "roadreg.cli", *args], capture_output=True, text=True)
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if "Warp CUDA warning" not in line]
    assert lines == [f"roadreg: error: {message}"]


def test_info_on_real_clouds(realdata):
    import json as _json

    clouds = sorted({c["cloud"] for c in _json.loads((realdata / "cases.json").read_text())["cases"]})
    for rel in clouds:
        r = CliRunner().invoke(cli, ["info", "--json", str(realdata / rel)])
        assert r.exit_code == 0, (rel, r.output)
        assert _json.loads(r.output)["points"] > 30_000


def test_render_writes_png_and_npz(tmp_path, rng):
    import cv2

    from roadreg.io.cameras import write_camera
    from roadreg.io.poses import write_pose
    from scenes import facing_pose, plane_cloud, small_camera

    write_cloud(tmp_path / "c.laz", plane_cloud(rng, 10.0, 8.0, 0.2))
    write_camera(tmp_path / "camera.json", small_camera())
    write_pose(tmp_path / "pose.json", facing_pose())
    args = ["render", "--cloud", str(tmp_path / "c.laz"), "--camera", str(tmp_path / "camera.json"), "--pose",
            str(tmp_path / "pose.json"), "--out", str(tmp_path / "v.png"), "--xyz-out", str(tmp_path / "m.npz"),
            "--device", "cpu", "--crop-radius", "50"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    img = cv2.imread(str(tmp_path / "v.png"), cv2.IMREAD_UNCHANGED)
    assert img.shape == (72, 96) and img.dtype == np.uint8
    with np.load(tmp_path / "m.npz") as z:
        assert z["xyz"].shape == (72, 96, 3) and z["xyz"].dtype == np.float64
        assert z["depth"].dtype == np.float32 and z["valid"].dtype == bool and z["gray"].dtype == np.float32
        assert z["valid"].mean() > 0.95
        # The plane is 10 m ahead. LAZ keeps 1 mm, and the few corner pixels whose windows hold too few
        # points for a plane take the centroid's depth instead: 99 % within 2 mm, all within 10 cm.
        err = np.abs(z["depth"][z["valid"]] - 10.0)
        assert np.percentile(err, 99) < 2e-3 and err.max() < 0.1
        assert np.isnan(z["xyz"][~z["valid"]]).all()
    missing = [str(tmp_path / "missing.json") if a.endswith("camera.json") else a for a in args]
    bad = CliRunner().invoke(cli, missing)
    assert bad.exit_code == 2 and "missing.json: no such file" in bad.output
    unknown = [str(tmp_path / "v.unknown") if a.endswith("v.png") else a for a in args]
    bad = CliRunner().invoke(cli, unknown)
    assert bad.exit_code == 2 and "v.unknown: OpenCV could not write an image with extension '.unknown'" in bad.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.laz", "camera.json", "m.npz", "pose.json", "v.png"]


def test_synth_writes_the_scene_folder(tmp_path):
    out = tmp_path / "scene"
    result = CliRunner().invoke(cli, ["synth", "--preset", "plaza", "--seed", "2", "--out", str(out),
                                      "--size", "320x180", "--points", "30000", "--cones", "3"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["camera.json", "cloud.laz", "gt.json", "image.png", "scene.json"]
    meta = json.loads((out / "scene.json").read_text())
    assert meta["preset"] == "plaza" and meta["seed"] == 2 and len(meta["cones"]) == 3
    assert len(read_cloud(out / "cloud.laz")) == 30000


@pytest.mark.parametrize("args, message", [
    (["--preset", "highway"], "unknown preset 'highway'"),
    (["--preset", "plaza", "--size", "9000x100"], "photo size"),
    (["--preset", "plaza", "--size", "1280"], "expected WxH, e.g. 1280x720, got '1280'"),
])
def test_synth_bad_options_exit_2(tmp_path, args, message):
    result = CliRunner().invoke(cli, ["synth", "--out", str(tmp_path / "s"), *args])
    assert result.exit_code == 2
    assert message in result.output


@pytest.mark.parametrize("pixel", ["640;360", "640", "u,v", "nan,3", "10,inf"])
def test_locate_names_a_bad_pixel_before_reading_anything(tmp_path, pixel):
    r = CliRunner().invoke(cli, ["locate", "--result", str(tmp_path / "result.json"), "--cloud", str(tmp_path / "c.laz"),
                                 "--camera", str(tmp_path / "camera.json"), "--pixel", "10,20", "--pixel", pixel])
    assert r.exit_code == 2
    assert f"expected two finite numbers U,V, got '{pixel}'" in r.output


def test_register_names_a_bad_edge_model_before_reading_anything(tmp_path):
    """--edges onnx needs --edge-model; a model that is not ONNX is named with the problem (exit 2)."""
    base = ["register", "--image", str(tmp_path / "photo.png"), "--cloud", str(tmp_path / "c.laz"), "--camera",
            str(tmp_path / "camera.json"), "--position", "1,2,3", "--out", str(tmp_path / "out"),
            "--refine-method", "edges", "--edges", "onnx"]
    r = CliRunner().invoke(cli, base)
    assert r.exit_code == 2 and "needs edge_model" in r.output
    junk = tmp_path / "boundaries.onnx"
    junk.write_bytes(b"not a model")
    r = CliRunner().invoke(cli, base + ["--edge-model", str(junk)])
    assert r.exit_code == 2 and "boundaries.onnx: not a loadable ONNX model" in r.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("option, message", [
    (["--crop-radius", "-1"], "crop radius must be a positive number of metres (or none), got -1.0"),
    (["--crop-radius", "nan"], "crop radius must be a positive number of metres (or none), got nan"),
    (["--min-margin", "nan"], "the similarity margin must be a finite number (or none), got nan"),
    (["--min-ground-gap", "inf"], "the ground gap must be a finite number (or none), got inf"),
    (["--edge-model", "hed.onnx"], "edge_model hed.onnx is read only by the onnx edge extractor, not 'canny'"),
    (["--view-step", "2"], "view_step_fov must be in (0, 1] (or none), got 2.0"),
])
def test_register_names_a_bad_option_before_reading_anything(tmp_path, option, message):
    r = CliRunner().invoke(cli, ["register", "--image", "missing.png", "--cloud", "missing.laz", "--camera",
                                 "missing.json", "--position", "1,2,3", "--out", str(tmp_path / "out"), *option])
    assert r.exit_code == 2
    assert r.output.strip() == f"roadreg: error: {message}"  # not the missing inputs: nothing was read
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["render", "register"])
def test_an_output_inside_a_file_is_named_before_reading_anything(tmp_path, command):
    (tmp_path / "notes.txt").write_text("kept")
    inside = str(tmp_path / "notes.txt" / "out")
    args = {"render": ["render", "--cloud", "missing.laz", "--camera", "missing.json", "--pose", "missing-pose.json",
                       "--out", inside + ".png"],
            "register": ["register", "--image", "missing.png", "--cloud", "missing.laz", "--camera", "missing.json",
                         "--position", "1,2,3", "--out", inside]}[command]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 2
    assert "notes.txt: is a file, not a folder" in r.output  # not the missing inputs: nothing was read
    assert (tmp_path / "notes.txt").read_text() == "kept"


def test_the_shared_options_map_their_zeros_to_none():
    """--view-step 0 asks for the fixed 8-yaw sweep, --crop-radius 0 for the whole cloud; the defaults are the
    library's."""
    from roadreg.cli.main import register_options
    from roadreg.pipeline import RegisterOptions

    shared = dict(crop_radius=300.0, matcher="auto", up="z", view_step=0.85, no_refine=False,
                  refine_method="photometric", edges="canny", edge_model=None, seed=0, min_margin=0.05,
                  min_ground_gap=0.02)
    assert register_options(**shared) == RegisterOptions()
    zeros = register_options(**{**shared, "view_step": 0.0, "crop_radius": 0.0})
    assert zeros.initial.view_step_fov is None and zeros.crop_radius_m is None
