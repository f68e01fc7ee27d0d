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
    sigma_rot_deg: float = float("inf")  # 1-sigma rotation uncertainty from J^T J (largest axis)
    sigma_trans_m: float = float("inf")  # 1-sigma camera-centre uncertainty (largest axis)
    work_scale: float = 1.0  # working image size / camera size
    timings_s: dict = field(default_factory=dict)
    # local NCC of the view rendered at the pose with the undistorted working photo (photometric only); for a
    # camera without distortion it is registration's check of that pose (same view, same render options)
    similarity: float | None = None
