"""Options of the initial guess (one frozen dataclass, a comment per field)."""
from __future__ import annotations

from dataclasses import dataclass, field

from roadreg.errors import InputError
from roadreg.render import RenderOptions

UP_CHOICES = ("z", "detect")


@dataclass(frozen=True)
class InitialGuessOptions:
    matcher: str = "auto"  # auto | xfeat | aliked-lightglue | sift (roadreg.match)
    yaws: int = 8  # virtual cameras over 360 deg at the rough position
    pitches_deg: tuple[float, ...] = (10.0, 22.0)  # their downward pitches
    # for a zoomed camera: at least so many views that neighbours overlap, their yaws at most this fraction of the
    # camera's horizontal field of view apart and their pitches of its vertical one, spread over pitch_span_deg
    # (None: yaws and pitches_deg as they are). 0.85 keeps the 8 yaws and 2 pitches down to 53 x 17.6 deg (the
    # synthetic suite's cameras, hku-mlcc's, KITTI's and nuScenes'; pjlab's 48.9 deg gets 9 yaws) and gives a
    # 31 deg camera 14 yaws. On 8 zoomed synthetic crops of 16-31 deg: 5 of 8 registered on the CPU and 6 on an
    # H100, none wrong, against 3 of 8 with 8 yaws. At stop 34 one H100 pose lay 3.0 m off on a pavement of 0.6 m
    # tiles; the ground scan (RegisterOptions.min_ground_gap) now refuses it (benchmarks/RESULTS.md, stop 35)
    view_step_fov: float | None = 0.85
    pitch_span_deg: tuple[float, float] = (4.0, 34.0)  # the downward pitches that view_step_fov's views cover
    work_side: int = 640  # the photo and the views are matched at this longer side (px); XFeat's training scale
    ransac_px: float = 4.0  # PnP inlier threshold at the working size (px)
    min_inliers: int = 25  # success needs at least this many PnP inliers
    min_spread: float = 0.12  # and their convex hull covering this fraction of the image (a wrong KITTI
    # pose passed at 0.10: inliers bunched in a corner constrain the pose weakly)
    max_rmse_px: float = 3.0  # and this inlier reprojection RMS at the working size (uniform errors under the
    # 4 px threshold give about 2.3 px; inliers crowding at the threshold mean a poor fit)
    min_similarity: float = 0.08  # and a re-render at the pose that correlates with the photo (local NCC)
    # geometry-only clouds (headlight/sky shading) instead need this many hypotheses (first-pass views, finer
    # yaws, score-search seeds) whose own PnP poses lie within 5 deg / 2 m of the pose: their shaded views score
    # 0.03-0.08 at the truth and off it on hku-mlcc, so the NCC threshold let a 5 deg pose through and turned
    # down a 2.3 deg one that four views agreed on (benchmarks/RESULTS.md, stop 12)
    min_agreeing_shaded: int = 2
    ambiguity: float = 0.7  # fail when a different pose gets this fraction of the best one's inliers
    max_centre_offset_m: float = 6.0  # the pose's centre must lie this close to the rough position
    max_roll_deg: float = 10.0  # roadside cameras hang level: more roll than this is a wrong pose
    # stop the yaw sweep at a view whose PnP has this many inliers, plausible and well spread (0: match all
    # views); wrong yaws reached 18-26 inliers on the hku-mlcc photos, right synthetic views ~300
    early_stop_inliers: int = 100
    rounds: int = 3  # re-render at the estimate and match again, at most this often
    candidates: int = 3  # hypotheses refined by re-rendering
    # if the sweep gives no verified pose (none, or two rivals): also try the yaws halfway between the sweep's
    # next to its best-supported views, where the right view is at most a quarter step off
    finer_yaws: bool = True
    score_search: bool = True  # if that fails too: score many low-resolution renders instead
    up: str = "z"  # z (world +z) or detect (ground plane fit around the rough position)
    # views rendered, matched and solved at once, and candidates re-rendered at once (None: the CPU's cores, 8 at
    # most); the answer is the same for any count, since every view's work is deterministic. With 16 on the GPU
    # machine's 16 cores the synthetic scenes' initial guess took 0.1-0.3 s longer, while views that started
    # before an early one settled it still ran to their end (benchmarks/RESULTS.md, stop 30)
    threads: int | None = None
    # of the ground-plane RANSAC; OpenCV's USAC seeds every PnP from its own parameters (randomGeneratorState 0),
    # so a view gives the same pose in any thread
    seed: int = 0
    render: RenderOptions = field(default_factory=RenderOptions)  # how views are rendered

    def __post_init__(self) -> None:
        if not 0 <= self.pitch_span_deg[0] < self.pitch_span_deg[1] <= 90:
            raise InputError(f"pitch_span_deg must be (low, high) within [0, 90], got {self.pitch_span_deg}")
        if self.view_step_fov is not None and not 0 < self.view_step_fov <= 1:
            raise InputError(f"view_step_fov must be in (0, 1] (or none), got {self.view_step_fov}")
        if self.yaws < 1 or not self.pitches_deg:
            raise InputError(f"need at least one yaw and one pitch, got {self.yaws} yaws, pitches {self.pitches_deg}")
        if self.up not in UP_CHOICES:
            raise InputError(f"unknown up axis {self.up!r}; expected one of {', '.join(UP_CHOICES)}")
        if not 64 <= self.work_side <= 4096:
            raise InputError(f"work_side must be in [64, 4096] px, got {self.work_side}")
        if self.early_stop_inliers < 0:
            raise InputError(f"early_stop_inliers must be >= 0, got {self.early_stop_inliers}")
        if self.threads is not None and self.threads < 1:
            raise InputError(f"threads must be >= 1 or None, got {self.threads}")
        if self.min_agreeing_shaded < 1:
            raise InputError(f"min_agreeing_shaded must be >= 1, got {self.min_agreeing_shaded}")
        if self.min_inliers < 6:
            raise InputError(f"min_inliers must be >= 6 (PnP needs them), got {self.min_inliers}")
