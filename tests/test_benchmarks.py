"""The benchmarks' accuracy table (bench_accuracy.print_table, which bench_ablation prints too) for known runs, and
the two accuracy benchmarks run end to end on a small scene."""
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_ablation  # noqa: E402
import bench_accuracy  # noqa: E402
from bench_accuracy import print_table  # noqa: E402
from reference import REFERENCE  # noqa: E402


def test_the_accuracy_table_counts_wrong_poses_apart_and_gives_their_medians(capsys):
    rows = [
        {"success": True, "rot_deg": 0.2, "centre_m": 0.10, "time_s": 10.0},
        {"success": True, "rot_deg": 0.4, "centre_m": 0.30, "time_s": 20.0},
        {"success": True, "rot_deg": 1.5, "centre_m": 0.20, "time_s": 30.0},  # right (under 5 deg), not within 1 deg
        {"success": True, "rot_deg": 12.0, "centre_m": 3.0, "time_s": 40.0},  # a wrong pose
        {"success": False, "reason": "initial guess failed", "time_s": 5.0},
    ]
    print_table({"set A": rows, "set B": rows[:1]}, yardstick_s=2.0)
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 4  # header, rule, a line per set
    cells = [c.strip() for c in out[2].strip().strip("|").split("|")]
    assert cells[:5] == ["set A", "5", "4", "1", "2"]  # runs, registered, wrong, within 1 deg / 0.5 m
    mean_rot, median_rot, mean_centre, median_centre, cones, time_s, yardsticks = (float(c) for c in cells[5:])
    # the errors are those of the right poses only; the time is every run's
    assert (mean_rot, median_rot) == pytest.approx((0.7, 0.4), abs=1e-3)
    assert (mean_centre, median_centre) == pytest.approx((0.2, 0.2), abs=1e-3)
    assert cones != cones  # no cone rows: NaN
    assert (time_s, yardsticks) == pytest.approx((20.0, 10.0), abs=0.05)
    assert out[3].startswith("| set B | 1 | 1 | 0 | 1 | 0.200 |")


def table_line(out: str, label: str) -> list[str]:
    """The cells of the table line whose first cell is `label`."""
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == label:
            return cells
    raise AssertionError(f"no table line {label!r} in:\n{out}")


@pytest.fixture
def reference():
    if not REFERENCE.is_file():
        pytest.skip(f"the reference renderer (the machine yardstick) is not at {REFERENCE}")
    return REFERENCE


def test_the_accuracy_benchmark_runs_to_its_table(capsys, reference):
    bench_accuracy.main(["synth", "--device", "cpu", "--presets", "intersection", "--seeds", "1", "--positions", "1",
                         "--points", "200000", "--size", "640x360", "--reference", str(reference)])
    out = capsys.readouterr().out
    cells = table_line(out, "intersection")
    assert cells[1:5] == ["1", "1", "0", "1"]  # runs, registered, wrong, within 1 deg / 0.5 m
    # a small scene's registration: well inside the protocol's 1 deg / 0.5 m (0.09 deg / 0.025 m when written)
    assert float(cells[5]) < 0.3 and float(cells[7]) < 0.1
    assert "machine yardstick" in out.splitlines()[-1]


def test_the_ablation_benchmark_runs_to_its_table_and_json(capsys, reference, tmp_path):
    path = tmp_path / "ablation.json"
    bench_ablation.main(["variants", "--device", "cpu", "--presets", "intersection", "--only", "default,15 cm voxels",
                         "--points", "200000", "--size", "640x360", "--reference", str(reference), "--json", str(path)])
    out = capsys.readouterr().out
    assert table_line(out, "default")[1:4] == ["1", "1", "0"]
    assert table_line(out, "15 cm voxels")[1] == "1"
    rows = json.loads(path.read_text())["rows"]
    assert [r["variant"] for r in rows] == ["default", "15 cm voxels"]
    assert rows[1]["points"] < rows[0]["points"]  # the thinned cloud was the one registered
    assert rows[0]["density_m2"] > rows[1]["density_m2"] > 0


def test_the_gpu_machines_cv2_shim_unprojects_as_opencv_does(monkeypatch):
    """benchmarks/device/cv2shim fills cv2.undistortPointsIter on the GPU machine, whose OpenCV lacks it: its rays
    must equal the real function's, corners of a strong distortion included (plain undistortPoints: 0.5 px off)."""
    import importlib.util

    import cv2
    import numpy as np

    from roadreg.camera import Camera

    cam = Camera(1280, 720, [[800, 0, 639.5], [0, 800, 359.5], [0, 0, 1]], [-0.28, 0.09, 0.001, -0.0006, -0.01])
    border = cam.border_pixels()
    want = cam.unproject(border)
    monkeypatch.delattr(cv2, "undistortPointsIter")
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "device" / "cv2shim" / "sitecustomize.py"
    spec = importlib.util.spec_from_file_location("cv2shim_sitecustomize", path)
    spec.loader.exec_module(importlib.util.module_from_spec(spec))
    got = cam.unproject(border)
    plain = cv2.undistortPoints(border.reshape(-1, 1, 2), cam.K, cam.dist).reshape(-1, 2)
    assert np.abs(cam.project(np.c_[plain, np.ones(len(plain))])[0] - border).max() > 0.3
    assert np.abs(cam.project(got)[0] - border).max() < 1e-5
    assert np.abs(got - want).max() < 1e-8
