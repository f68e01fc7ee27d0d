"""Host-side camera parameters for the Warp kernels (and their NumPy twins)."""
from __future__ import annotations

import numpy as np

from roadreg.camera import Camera


def valid_radius2(camera: Camera, margin: float = 1.15) -> float:
    """Largest squared normalised radius the kernels accept: that of the image's border rays, with a margin.

    Past it a distortion polynomial can fold points from outside the view back inside.
    """
    rays = camera.unproject(camera.border_pixels())
    r2 = (rays[:, 0] ** 2 + rays[:, 1] ** 2) / np.maximum(rays[:, 2], 1e-9) ** 2
    return float(r2.max() * margin * margin)


def camera_params(camera: Camera, near: float = 0.1) -> dict:
    """The fields of kernels.camera.CameraParams as plain floats/arrays."""
    d = camera.dist14()
    f = camera.fisheye4()
    fisheye = camera.model == "fisheye"
    return {
        "fx": camera.fx, "fy": camera.fy, "cx": camera.cx, "cy": camera.cy, "skew": float(camera.K[0, 1]),
        "width": camera.width, "height": camera.height, "model": 1 if fisheye else 0,
        "k_a": f if fisheye else d[0:4], "k_b": np.zeros(4) if fisheye else d[4:8],
        "k_c": np.zeros(4) if fisheye else d[8:12], "tilt": camera.tilt_matrix(),
        "r2_max": valid_radius2(camera), "near": float(near), "distorted": int(camera.is_distorted),
    }


def to_warp_struct(params: dict):
    """A kernels.camera.CameraParams filled from `camera_params`."""
    import warp as wp

    from roadreg.kernels.camera import CameraParams

    s = CameraParams()
    for key in ("fx", "fy", "cx", "cy", "skew", "r2_max", "near"):
        setattr(s, key, float(params[key]))
    for key in ("width", "height", "model", "distorted"):
        setattr(s, key, int(params[key]))
    for key in ("k_a", "k_b", "k_c"):
        setattr(s, key, wp.vec4(*[float(v) for v in params[key]]))
    s.tilt = wp.mat33(*[float(v) for v in np.asarray(params["tilt"]).reshape(-1)])
    return s
