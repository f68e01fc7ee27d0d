"""`roadreg demo`: the packaged street scene, loaded and rendered end to end.

Registration (initial guess and refinement) joins the demo when those stages land;
today it shows the renderer on the packaged data: a view at the camera's pose and
the 3D point behind every pixel.
"""
from __future__ import annotations

import logging
import time
from importlib import resources
from pathlib import Path

from roadreg.io import read_camera, read_cloud, read_pose
from roadreg.io.images import write_image
from roadreg.render import Renderer

log = logging.getLogger(__name__)


def demo_files() -> dict[str, Path]:
    """Paths of the packaged demo cloud, camera and pose."""
    root = resources.files("roadreg.data")
    return {name: Path(str(root / f"demo_{name}")) for name in ("cloud.laz", "camera.json", "pose.json")}


def run_demo(out_dir: str | Path, device: str | None = None) -> dict:
    """Load the demo scene, render it at its pose into out_dir/view.png; returns a summary."""
    files = demo_files()
    t0 = time.perf_counter()
    cloud = read_cloud(files["cloud.laz"])
    camera = read_camera(files["camera.json"])
    pose = read_pose(files["pose.json"])
    t_load = time.perf_counter() - t0
    log.info("demo scene: %d points, camera %dx%d, loaded in %.2f s", len(cloud), camera.width, camera.height, t_load)
    renderer = Renderer(cloud, device=device)
    view = renderer.render(camera, pose)
    t_render = time.perf_counter() - t0 - t_load
    out = Path(out_dir)
    write_image(out / "view.png", view.gray_uint8())
    return {
        "points": len(cloud), "device": renderer.device, "image": camera.size, "camera_centre": pose.centre_world.tolist(),
        "rendered_fraction": float(view.valid.mean()), "load_s": t_load, "render_s": t_render,
        "view": str(out / "view.png"),
    }
