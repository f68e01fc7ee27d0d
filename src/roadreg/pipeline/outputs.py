"""What `roadreg register` writes: result.json (the contract's schema), overlay.png and compare.png."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from roadreg import __version__
from roadreg.camera import Camera
from roadreg.edges import line_segments
from roadreg.io.atomic import write_text
from roadreg.io.images import write_image
from roadreg.pipeline.register import Registration
from roadreg.render import Renderer, RenderResult
from roadreg.render.fill import fill_holes

OVERLAY_SIDE = 1920  # overlays and comparisons are drawn at this longer side at most (px)
GREEN = (0, 255, 0)
MIN_SEGMENT = 0.01  # overlay line segments at least this fraction of the longer image side


def result_dict(reg: Registration, inputs: dict, timings_s: dict) -> dict:
    """result.json: success, reason, the pose both ways, the centre, quality, timings, inputs, version."""
    pose = reg.pose
    return {
        "success": reg.success,
        "reason": reg.reason,
        "T_cam_from_world": None if pose is None else pose.T_cam_from_world.tolist(),
        "T_world_from_cam": None if pose is None else pose.T_world_from_cam.tolist(),
        "camera_centre": None if pose is None else pose.centre_world.tolist(),
        "quality": reg.quality(),
        "timings_s": {k: round(float(v), 3) for k, v in timings_s.items()},
        "inputs": inputs,
        "version": f"roadreg {__version__}",
    }


def write_result(path: str | Path, result: dict) -> None:
    write_text(path, json.dumps(result, indent=2) + "\n")


def _as_bgr8(image: np.ndarray) -> np.ndarray:
    if image.dtype != np.uint8:
        image = np.clip(image.astype(np.float32) / (65535.0 if image.dtype == np.uint16 else 1.0) * 255, 0, 255).astype(np.uint8)
    return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image[..., :3]


def failure_image(bgr: np.ndarray, reason: str | None) -> np.ndarray:
    """The photo with the reason it could not be registered written on it."""
    out = bgr.copy()
    cv2.putText(out, "not registered: " + (reason or "")[:90], (10, 30), cv2.FONT_HERSHEY_SIMPLEX,
                0.6, (0, 0, 255), 2, cv2.LINE_AA)
    return out


def overlay_image(bgr: np.ndarray, view: RenderResult) -> np.ndarray:
    """The photo (BGR, the view's size) with the line segments of the view rendered at the pose, through the
    camera's own lens, in green."""
    out = bgr.copy()
    h, w = view.valid.shape
    for x0, y0, x1, y1 in line_segments(fill_holes(view.gray, view.valid), MIN_SEGMENT * max(h, w)):
        mid_y, mid_x = int(round((y0 + y1) / 2)), int(round((x0 + x1) / 2))
        if view.valid[min(mid_y, h - 1), min(mid_x, w - 1)]:  # not the render's hole borders
            cv2.line(out, (int(round(x0)), int(round(y0))), (int(round(x1)), int(round(y1))), GREEN, 1, cv2.LINE_8)
    return out


def compare_image(bgr: np.ndarray, view: RenderResult, cells: int = 8) -> np.ndarray:
    """A checkerboard of the photo (gray) and the rendered view: misalignment shows at the seams."""
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    h, w = gray.shape
    side = max(h, w) // cells
    yy, xx = np.mgrid[0:h, 0:w]
    board = ((yy // side + xx // side) % 2).astype(bool)
    return np.where(board, view.gray_uint8(), gray).astype(np.uint8)


def write_images(out_dir: Path, renderer: Renderer, camera: Camera, photo: np.ndarray, reg: Registration) -> list[Path]:
    """overlay.png always; compare.png when there is a pose (both from one render at the display size)."""
    bgr, cam = camera.fit_image(_as_bgr8(photo), OVERLAY_SIDE)
    overlay = out_dir / "overlay.png"
    if reg.pose is None:
        write_image(overlay, failure_image(bgr, reg.reason))
        return [overlay]
    view = renderer.render(cam, reg.pose)
    write_image(overlay, overlay_image(bgr, view))
    write_image(out_dir / "compare.png", compare_image(bgr, view))
    return [overlay, out_dir / "compare.png"]
