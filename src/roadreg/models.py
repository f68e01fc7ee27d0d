"""Loading an ONNX model (data/models) with onnxruntime, with errors that name the file and the problem."""
from __future__ import annotations

from pathlib import Path

from roadreg.errors import ModelError


def load_session(path: str | Path, inputs: dict[str, int], outputs: tuple[str, ...]):
    """An onnxruntime InferenceSession for `path`, checked to have the named inputs (with their rank) and outputs."""
    path = Path(path)
    if not path.is_file():
        raise ModelError("model file not found (see data/models/README.md for how to make it)", path)
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.log_severity_level = 3
    try:
        session = ort.InferenceSession(str(path), options, providers=_providers(ort))
    except Exception as exc:  # onnxruntime raises its own untyped errors for corrupt files
        raise ModelError(f"not a loadable ONNX model ({str(exc).splitlines()[0][:160]})", path) from exc
    have_in = {i.name: len(i.shape) for i in session.get_inputs()}
    have_out = [o.name for o in session.get_outputs()]
    for name, rank in inputs.items():
        if have_in.get(name) != rank:
            raise ModelError(f"expected an input {name!r} of rank {rank}, found inputs {have_in}", path)
    missing = [o for o in outputs if o not in have_out]
    if missing:
        raise ModelError(f"expected outputs {list(outputs)}, found {have_out}", path)
    return session


def _providers(ort) -> list[str]:
    available = ort.get_available_providers()
    return [p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in available]
