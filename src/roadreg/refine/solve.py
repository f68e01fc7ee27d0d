"""The refinement's entry point: the method of the options, with the BLAS library's threads set meanwhile."""
from __future__ import annotations

import numpy as np

from roadreg.camera import Camera
from roadreg.pose import Pose
from roadreg.refine.blas import blas_threads
from roadreg.refine.edges import refine_edges
from roadreg.refine.options import RefineOptions
from roadreg.refine.photometric import refine_photometric
from roadreg.refine.report import Refinement
from roadreg.refine.views import refine_views
from roadreg.render import Renderer


def refine(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, initial: Pose,
           options: RefineOptions | None = None) -> Refinement:
    """Refine `initial` (T_cam_from_world) against the photo (H, W) float gray in [0, 1] with the method of
    options.method: "photometric" (roadreg.refine.photometric), "edges" (line features, roadreg.refine.edges) or "views"
    (pooled views, roadreg.refine.views), with the BLAS library on options.blas_threads threads meanwhile."""
    opts = options or RefineOptions()
    with blas_threads(opts.blas_threads):
        if opts.method == "photometric":
            return refine_photometric(renderer, camera, photo_gray, initial, opts)
        if opts.method == "views":
            return refine_views(renderer, camera, photo_gray, initial, opts)
        return refine_edges(renderer, camera, photo_gray, initial, opts)
