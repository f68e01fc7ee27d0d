"""The benchmarks' accuracy table (bench_accuracy.print_table, which bench_ablation prints too) for known runs."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_accuracy import print_table  # noqa: E402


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
