import pytest

from conftest import warp_devices
from roadreg.device import resolve_device
from roadreg.errors import DeviceError

HAS_CUDA = len(warp_devices()) > 1


def test_cpu_and_auto(monkeypatch):
    assert resolve_device("cpu") == "cpu"
    assert resolve_device("auto") == ("cuda:0" if HAS_CUDA else "cpu")
    monkeypatch.setenv("ROADREG_DEVICE", "cpu")
    assert resolve_device(None) == "cpu"


def test_unknown_device():
    with pytest.raises(DeviceError, match="unknown device 'tpu'"):
        resolve_device("tpu")


@pytest.mark.skipif(HAS_CUDA, reason="needs a machine without CUDA")
def test_cuda_absent_is_a_clear_error_and_exit_2(tmp_path):
    from click.testing import CliRunner

    from roadreg.cli.main import cli

    with pytest.raises(DeviceError, match="CUDA was requested"):
        resolve_device("cuda")
    r = CliRunner().invoke(cli, ["demo", "--out", str(tmp_path), "--device", "cuda"])
    assert r.exit_code == 2 and "CUDA was requested (--device cuda) but Warp finds no CUDA device" in r.output
