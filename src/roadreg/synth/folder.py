"""The synthetic scene folder of the contract: cloud.laz, image.png, camera.json, gt.json, scene.json."""
from __future__ import annotations

import datetime
import json
from pathlib import Path

from roadreg.errors import InputError
from roadreg.io import write_camera, write_cloud, write_pose
from roadreg.io.atomic import write_text
from roadreg.io.images import write_image
from roadreg.synth.scene import SynthOptions, SynthScene, generate_scene

# A fixed LAS header date keeps same-seed folders byte-identical.
SURVEY_DATE = datetime.date(2026, 1, 1)
FILES = ("cloud.laz", "image.png", "camera.json", "gt.json", "scene.json")


def scene_metadata(scene: SynthScene) -> dict:
    """scene.json: the rough position, the cones (world point and its pixel), preset and seed."""
    return {
        "rough_position": scene.rough_position_world.tolist(),
        "cones": [{"world": w.tolist(), "pixel": p.tolist()} for w, p in zip(scene.cones_world, scene.cones_px)],
        "preset": scene.preset,
        "seed": scene.seed,
        "origin": scene.origin_world.tolist(),
        "survey_sun": list(scene.survey_light.sun_dir),
        "photo_sun": list(scene.photo_light.sun_dir),
    }


def write_scene(scene: SynthScene, out_dir: str | Path) -> dict[str, Path]:
    """Write the scene's files into out_dir (created if needed), each atomically."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("output exists and is not a folder", out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in FILES}
    write_cloud(paths["cloud.laz"], scene.cloud, creation_date=SURVEY_DATE)
    write_image(paths["image.png"], scene.image_bgr)
    write_camera(paths["camera.json"], scene.camera)
    write_pose(paths["gt.json"], scene.pose)
    write_text(paths["scene.json"], json.dumps(scene_metadata(scene), indent=2) + "\n")
    return paths


def make_scene(preset: str, seed: int, out_dir: str | Path, options: SynthOptions | None = None) -> dict[str, Path]:
    """Generate preset `preset` with `seed` and write its folder; returns the file paths."""
    return write_scene(generate_scene(preset, seed, options or SynthOptions()), out_dir)
