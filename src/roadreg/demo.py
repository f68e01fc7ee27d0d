"""`roadreg demo`: a synthetic roadside scene generated, registered from its rough position, and evaluated.

Everything runs on this machine in about a minute (CPU): the scene (roadreg.synth) has
exact ground truth, so the demo can print how far the registered pose is from it and
how well distances between the scene's traffic cones are measured with it.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from roadreg.device import resolve_device
from roadreg.evaluate import evaluate_files
from roadreg.io.atomic import write_text
from roadreg.pipeline import register_files
from roadreg.synth import SynthOptions, make_scene

log = logging.getLogger(__name__)
DEMO_PRESET, DEMO_SEED = "intersection", 1
DEMO_SCENE = SynthOptions(width=1280, height=720, points=1_000_000)


def run_demo(out_dir: str | Path, device: str | None = None, preset: str = DEMO_PRESET, seed: int = DEMO_SEED) -> dict:
    """out_dir/scene (the synthetic inputs), out_dir/registration (result.json, overlay.png, compare.png) and
    out_dir/evaluation.json; returns the summary printed by the CLI."""
    device = resolve_device(device)  # a missing GPU is reported before the scene is made
    out = Path(out_dir)
    scene = out / "scene"
    make_scene(preset, seed, scene, DEMO_SCENE)
    rough = np.array(json.loads((scene / "scene.json").read_text())["rough_position"], np.float64)
    run = register_files(scene / "image.png", scene / "cloud.laz", scene / "camera.json", rough,
                         out / "registration", device=device)
    summary = {"preset": preset, "seed": seed, "success": run.result["success"], "reason": run.result["reason"],
               "stage": run.result["quality"]["stage"], "timings_s": run.result["timings_s"],
               "result": str(out / "registration" / "result.json")}
    if run.registration.success:
        summary["errors"] = evaluate_files(out / "registration" / "result.json", scene / "gt.json", scene, device)
    write_text(out / "evaluation.json", json.dumps(summary, indent=2) + "\n")
    return summary
