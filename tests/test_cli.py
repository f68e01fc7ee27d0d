import json

import numpy as np
from click.testing import CliRunner

from roadreg import __version__
from roadreg.cli.main import cli
from roadreg.cloud import PointCloud
from roadreg.io import write_cloud


def test_version_and_help():
    r = CliRunner().invoke(cli, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"roadreg {__version__}"
    r = CliRunner().invoke(cli, ["--help"])
    assert r.exit_code == 0 and "info" in r.output


def test_info_prints_statistics(tmp_path, rng):
    xyz = np.array([692571.93, 5339110.80, 10.0]) + np.concatenate(
        [rng.uniform(0, 10, size=(1000, 2)), np.zeros((1000, 1))], axis=1)
    write_cloud(tmp_path / "c.laz", PointCloud.from_world(xyz, rgb=np.full((1000, 3), 9, np.uint8)))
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


def test_usage_error_is_exit_2():
    assert CliRunner().invoke(cli, ["info"]).exit_code == 2
    assert CliRunner().invoke(cli, ["nonsense"]).exit_code == 2


def test_info_on_real_clouds(realdata):
    import json as _json

    clouds = sorted({c["cloud"] for c in _json.loads((realdata / "cases.json").read_text())["cases"]})
    for rel in clouds:
        r = CliRunner().invoke(cli, ["info", "--json", str(realdata / rel)])
        assert r.exit_code == 0, (rel, r.output)
        assert _json.loads(r.output)["points"] > 30_000
