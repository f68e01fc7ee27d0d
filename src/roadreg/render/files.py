"""`roadreg render`: files in, a view PNG (and the per-pixel maps as NPZ) out, atomically."""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from roadreg.io import read_camera, read_cloud, read_pose
from roadreg.io.atomic import check_writable_dir, write_bytes
from roadreg.io.images import check_image_path, write_image
from roadreg.render.renderer import RenderOptions, Renderer, RenderResult


def render_files(
    cloud_path: str | Path,
    camera_path: str | Path,
    pose_path: str | Path,
    out_png: str | Path,
    xyz_out: str | Path | None = None,
    options: RenderOptions = RenderOptions(),
    device: str | None = None,
    crop_radius: float | None = None,
) -> RenderResult:
    """Render the cloud at the pose; with crop_radius, only points within it of the camera centre are read."""
    check_image_path(out_png)
    for out in (out_png, xyz_out):
        if out is not None:
            check_writable_dir(Path(out).parent)
    camera = read_camera(camera_path)
    pose = read_pose(pose_path)
    centre = tuple(pose.centre_world) if crop_radius is not None else None
    cloud = read_cloud(cloud_path, crop_centre_world=centre, crop_radius=crop_radius)
    result = Renderer(cloud, device=device, options=options).render(camera, pose)
    write_image(out_png, result.gray_uint8())
    if xyz_out is not None:
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **result.as_npz_dict())
        write_bytes(xyz_out, buffer.getvalue())
    return result
