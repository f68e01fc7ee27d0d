"""What a refinement returns."""
from __future__ import annotations

from dataclasses import dataclass, field

from roadreg.pose import Pose


@dataclass(frozen=True)
class Refinement:
    success: bool
    reason: str | None
    pose: Pose | None  # T_cam_from_world; None on failure
    rms_px: float = float("inf")  # RMS of the inlier residuals at the working size
    inlier_fraction: float = 0.0  # of the associated samples at the finest radius
    samples: int = 0  # associated edge samples at the end
    # 1-sigma rotation and camera-centre uncertainty of the fit, largest axis (roadreg.refine.geometry.sigmas):
    # residuals may share an error within an image tile, but a bias of the whole view is not seen, so it is a
    # floor: errors were 1-13 times it on converged synthetic runs (benchmarks/RESULTS.md, stop 18); the feature-metric
    # alignment's was 6-59 times below the rotation error on hku-mlcc (stop 19), so the pooled views report the larger
    sigma_rot_deg: float = float("inf")
    sigma_trans_m: float = float("inf")
    work_scale: float = 1.0  # working image size / camera size
    timings_s: dict = field(default_factory=dict)
    # local NCC of the view rendered at the pose with the undistorted working photo (photometric only); for a
    # camera without distortion it is registration's check of that pose (same view, same render options)
    similarity: float | None = None
    # on failure: the method's pose ended beyond RefineOptions.max_move_deg / max_move_m from the start, or the
    # pooled views' rounds moved it on to the last (RefineOptions.views_rounds)
    left_start: bool = False
    rounds: int = 1  # the method's rounds (the pooled views start another from a pose that moved far)
    # the pose (T_cam_from_world) the last round started from when not the initial one: the move bound's origin
    started_from: Pose | None = None
