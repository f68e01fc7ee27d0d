"""The refinement's entry point: the method of the options, with the BLAS library's threads set meanwhile, and
the bound on how far any method may move the pose."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from roadreg.camera import Camera
from roadreg.pose import Pose
from roadreg.refine.blas import blas_threads
from roadreg.refine.edges import refine_edges
from roadreg.refine.features import refine_features
from roadreg.refine.geometry import moved
from roadreg.refine.options import RefineOptions
from roadreg.refine.photometric import refine_photometric
from roadreg.refine.report import Refinement
from roadreg.refine.views import refine_views
from roadreg.render import Renderer


def refine(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
           options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) against the photo (H, W) float gray in [0, 1] with the method of
    options.method: "photometric" (roadreg.refine.photometric), "edges" (line features, roadreg.refine.edges),
    "views" (pooled views, roadreg.refine.views) or "features" (feature-metric, roadreg.refine.features), with the
    BLAS library on options.blas_threads threads meanwhile. A pose further than options.max_move_deg / max_move_m
    from `initial` (from the start of the pooled views' last round) is a failure: it left the start's basin."""
    opts = options or RefineOptions()
    methods = {"photometric": refine_photometric, "views": refine_views, "edges": refine_edges,
               "features": refine_features}
    with blas_threads(opts.blas_threads):
        result = methods[opts.method](renderer, camera, photo_gray, initial, opts)
    if not result.success:
        return result
    origin = result.started_from or initial  # the pooled views' later rounds start from the pose of the one before
    d_rot, d_pos = moved(result.pose.T_cam_from_world, origin.T_cam_from_world)
    if d_rot > opts.max_move_deg or d_pos > opts.max_move_m:
        return replace(result, success=False, pose=None, left_start=True,
                       reason=f"{opts.method}: the refined pose is {d_rot:.1f} deg / {d_pos:.2f} m from the start "
                              f"(allowed {opts.max_move_deg} deg / {opts.max_move_m} m)")
    return result
