"""Registration of one photo: initial guess from a rough position (or a given pose), then refinement.

The refined pose replaces the initial one only when the view rendered at it resembles the
photo at least as well (local NCC): refinement can lock onto wrong edges, and the
similarity is the one check that needs no ground truth. Pooled views (the refinement of
clouds without colour or intensity) are the exception: they verify their pose by their
own PnP, since shaded views score as low at the truth as off it, and when they fail no pose
is claimed. For the others the pose claimed must stand out: its view must resemble the photo
clearly better than it resembles the photo shifted a few pixels, and better than the view fits
it with the camera moved anywhere else along the ground nearby (roadreg.ground_scan), or no
pose is claimed.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from roadreg.camera import Camera
from roadreg.errors import InputError
from roadreg.ground_scan import ground_scan
from roadreg.initial import InitialGuess, InitialGuessOptions, initial_guess
from roadreg.initial.up import detect_up
from roadreg.io.images import full_scale, to_gray_float
from roadreg.pose import Pose
from roadreg.refine import REFINE_METHODS, Refinement, RefineOptions, refine
from roadreg.render import Renderer
from roadreg.render.values import resolve_appearance
from roadreg.similarity import local_ncc, local_ncc_shifted

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RegisterOptions:
    crop_radius_m: float | None = 300.0  # read only the cloud within this of the rough position (None: all)
    initial: InitialGuessOptions = field(default_factory=InitialGuessOptions)
    refine: RefineOptions = field(default_factory=RefineOptions)
    do_refine: bool = True
    # the refinement method for a found initial pose when the cloud has neither colour nor intensity (None: keep
    # the initial pose): its views are shaded from geometry, whose intensities the photo does not share. On
    # hku-mlcc the photometric refinement moved all 9 such poses it was allowed to keep away from the truth
    # (0.29 -> 0.97 deg at worst); pooled views bring them closer (benchmarks/RESULTS.md)
    shaded_method: str | None = "views"
    # a cloud with colour or intensity: the pose claimed must score this much local NCC above the best of the
    # photo shifted by similarity_shift_px (at the check's size) up, down, left or right, which is what turning
    # the camera that far about its x or y axis does to the view, to first order (None: no test). At the truth
    # the margin was 0.14-0.62 on the 18 synthetic scenes and 0.175 on pjlab's auto_calib sweep; KITTI's and
    # nuScenes' sweeps, whose intensity views match their photos no better at the truth than off it, gave -0.073
    # to +0.030 there (pjlab's manual_calib -0.004), and a KITTI pose registered 3.3 deg off gave 0.009
    # (benchmarks/RESULTS.md, stop 33)
    min_similarity_margin: float | None = 0.05
    similarity_shift_px: int = 12
    # a cloud with colour or intensity: with the camera centre moved anywhere along the ground up to
    # ground_scan_m, the pose's view (its textured pixels as fixed 3D samples) must fit the photo by this much
    # better, in correlation, than at any separate peak (roadreg.ground_scan; None: no test). A camera zoomed to
    # 29 deg on a pavement of 0.6 m tiles fitted equally at centres 0.6 m apart (gaps 0.000-0.008) and was
    # registered 1.2-3.0 m off along the road; the synthetic suite's textured poses gave 0.063-0.28 on the CPU,
    # and on the H100 one pose 1.8 deg off gave -0.014; pjlab's sweeps 0.064-0.133 (benchmarks/RESULTS.md, stop 35)
    min_ground_gap: float | None = 0.02
    ground_scan_m: float = 3.0

    def __post_init__(self) -> None:
        if self.crop_radius_m is not None and not (np.isfinite(self.crop_radius_m) and self.crop_radius_m > 0):
            raise InputError(f"crop radius must be a positive number of metres (or none), got {self.crop_radius_m}")
        if self.min_similarity_margin is not None and not np.isfinite(self.min_similarity_margin):
            raise InputError(f"the similarity margin must be a finite number (or none), got "
                             f"{self.min_similarity_margin}")
        if self.min_ground_gap is not None and not np.isfinite(self.min_ground_gap):
            raise InputError(f"the ground gap must be a finite number (or none), got {self.min_ground_gap}")
        if not (np.isfinite(self.ground_scan_m) and self.ground_scan_m > 0):
            raise InputError(f"ground_scan_m must be a positive number of metres, got {self.ground_scan_m}")
        if self.similarity_shift_px < 1:
            raise InputError(f"similarity_shift_px must be >= 1, got {self.similarity_shift_px}")
        if self.shaded_method is not None and self.shaded_method not in REFINE_METHODS:
            raise InputError(f"unknown shaded_method {self.shaded_method!r}; expected None or one of "
                             f"{', '.join(REFINE_METHODS)}")


@dataclass(frozen=True)
class Registration:
    success: bool
    reason: str | None  # one sentence on failure, None on success
    pose: Pose | None  # T_cam_from_world; None on failure
    stage: str = ""  # whose pose is reported: "refine", "initial" or "given"
    similarity: float = 0.0  # local NCC of the view rendered at the pose with the photo
    initial: InitialGuess | None = None
    refinement: Refinement | None = None
    note: str | None = None  # e.g. why the refined pose was not kept
    timings_s: dict = field(default_factory=dict)
    # similarity minus the best of the shifted photo's (RegisterOptions.min_similarity_margin); None: not tested
    similarity_margin: float | None = None
    # the pose's fit minus the best separate fit along the ground (RegisterOptions.min_ground_gap); None: not tested
    ground_gap: float | None = None

    def quality(self) -> dict:
        """The result.json quality block."""
        q = {"stage": self.stage, "similarity": round(self.similarity, 4), "note": self.note}
        if self.similarity_margin is not None:
            q["similarity_margin"] = round(self.similarity_margin, 4)
        if self.ground_gap is not None:
            q["ground_gap"] = _finite(self.ground_gap)
        if self.initial is not None:
            q.update(initial_inliers=self.initial.inliers, initial_spread=round(self.initial.spread, 4),
                     initial_rmse_px=_finite(self.initial.rmse_px), initial_strategy=self.initial.strategy,
                     views_tried=self.initial.tried)
        if self.refinement is not None:
            r = self.refinement
            q.update(refine_success=r.success, refine_reason=r.reason, residual_rms_px=_finite(r.rms_px),
                     inlier_fraction=round(r.inlier_fraction, 4), edge_samples=r.samples, refine_rounds=r.rounds,
                     sigma_rot_deg=_finite(r.sigma_rot_deg), sigma_trans_m=_finite(r.sigma_trans_m))
        return q


def _finite(v: float) -> float | None:
    return round(float(v), 5) if np.isfinite(v) else None


class _SimilarityCheck:
    """Local NCC between the photo and the view rendered at a pose, at a fixed working size."""

    def __init__(self, renderer: Renderer, camera: Camera, photo_gray: np.ndarray, side: int):
        self.renderer = renderer
        self.photo, self.camera = camera.fit_image(np.asarray(photo_gray, np.float32), side)
        self._last: tuple | None = None  # (pose, render options, view) of the latest render

    def view(self, pose: Pose, render_options):
        """The view rendered at pose with the check's camera (the latest one is kept)."""
        if self._last is None or self._last[0] is not pose or self._last[1] != render_options:
            self._last = (pose, render_options, self.renderer.render(self.camera, pose, render_options))
        return self._last[2]

    def __call__(self, pose: Pose, render_options) -> float:
        view = self.view(pose, render_options)
        return local_ncc(view.gray, self.photo, view.valid)

    def margin(self, pose: Pose, render_options, shift_px: int) -> float:
        """The pose's score minus the best score of the photo shifted by shift_px up, down, left or right."""
        shifts = [(0, 0), (-shift_px, 0), (shift_px, 0), (0, -shift_px), (0, shift_px)]
        view = self.view(pose, render_options)
        scores = local_ncc_shifted(view.gray, self.photo, view.valid, shifts)
        return float(scores[0] - scores[1:].max())


def register(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, position_world: np.ndarray | None,
             options: RegisterOptions | None = None, init_pose: Pose | None = None) -> Registration:
    """The camera's pose (T_cam_from_world) from its photo (H, W) float gray in [0, 1] (uint8, uint16 and BGR are
    converted) and a rough position (3,) in the world frame, or refined from init_pose when one is given (the
    position is then not needed)."""
    opts = options or RegisterOptions()
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    guess = None
    photo_gray = full_scale(to_gray_float(np.asarray(photo_gray)))
    camera.check_image(photo_gray.shape)
    camera.check_invertible()
    if init_pose is None:
        position_world = np.asarray(position_world if position_world is not None else np.nan, np.float64)
        if position_world.shape != (3,) or not np.isfinite(position_world).all():
            raise InputError(f"registration needs a rough position (3 finite numbers, world frame) or an initial "
                             f"pose, got {position_world.tolist()}")
        guess = initial_guess(renderer, camera, photo_gray, position_world, opts.initial)
        timings["initial_guess"] = time.perf_counter() - t0
        if not guess.success:
            return Registration(False, f"initial guess failed: {guess.reason}", None, initial=guess, timings_s=timings)
        start, stage = guess.pose, "initial"
    else:
        start, stage = init_pose, "given"
    # compared at the refinement's working size: at 640 px the check could not tell 0.7 deg from the truth on the
    # demo scene (NCC 0.584 vs 0.567); at 1280 px it did (0.479 vs 0.577)
    check = _SimilarityCheck(renderer, camera, photo_gray, opts.refine.work_side)
    pose, note, refinement, similarity = start, None, None, None  # the similarity of `pose`, once rendered
    shaded = resolve_appearance(renderer.cloud, opts.refine.render.appearance) not in ("rgb", "intensity")
    refine_opts = opts.refine
    if shaded and opts.shaded_method is not None:
        refine_opts = opts.refine.for_shaded_views(opts.shaded_method)
    if opts.do_refine and shaded and stage == "initial" and opts.shaded_method is None:
        note = ("refinement skipped: the cloud has no colour or intensity (shaded_method None); the verified "
                "initial pose is reported")
    elif opts.do_refine:
        t1 = time.perf_counter()
        refinement = refine(renderer, camera, photo_gray, start, refine_opts)
        timings["refine"] = time.perf_counter() - t1
        if not refinement.success and stage == "given":  # nothing was verified: no pose to claim
            return Registration(False, f"refinement from the given pose failed: {refinement.reason}", None,
                                refinement=refinement, timings_s=timings)
        if not refinement.success and refine_opts.method == "views":
            # the pooled views' PnP on hundreds of matches checks the initial pose as no local method does. Rounds
            # that move it far and never settle speak against it; too few matches leave it unconfirmed. On hku-mlcc
            # (H100) a first round that moved 6.6 deg had left its initial pose reported, 6.6 deg / 1.45 m off; from
            # the truth 6.5-15 deg off, 18 of 24 runs settled 0.12-0.59 deg from it and 6 found too few matches,
            # which no dense-map run from an initial guess did, on three machines (benchmarks/RESULTS.md, stop 30)
            verdict = "contradict" if refinement.left_start else "cannot confirm"
            return Registration(False, f"the pooled views {verdict} the initial pose: {refinement.reason}", None,
                                initial=guess, refinement=refinement, timings_s=timings)
        if not refinement.success:
            note = f"refinement failed ({refinement.reason}); the verified initial pose is reported"
        elif refine_opts.method == "views":
            # pooled views verify their pose by their own PnP (hundreds of inliers, a bounded move); the local NCC
            # of shaded views with a photo is noise there (0.03-0.08 at the truth and off it on hku-mlcc), and it
            # turned down poses that had come closer to the truth (benchmarks/RESULTS.md, stop 11)
            pose, stage, similarity = refinement.pose, "refine", check(refinement.pose, opts.initial.render)
        else:
            # the photometric refinement scored its pose on this very view when the camera has no distortion (it
            # works on the undistorted photo); on the undistorted view instead of the raw one, the check kept the
            # initial pose of one straight-road run that the raw check refines (benchmarks/RESULTS.md, stop 8)
            similarity = check(start, opts.initial.render)
            same_view = (refinement.similarity is not None and not camera.is_distorted
                         and opts.refine.render == opts.initial.render)
            refined_similarity = refinement.similarity if same_view else check(refinement.pose, opts.initial.render)
            if refined_similarity >= similarity:
                pose, stage, similarity = refinement.pose, "refine", refined_similarity
            else:
                note = (f"the refined pose was not kept: its view resembles the photo less (local NCC "
                        f"{refined_similarity:.3f} < {similarity:.3f})")
    if similarity is None:  # the start stands, and nothing compared it
        similarity = check(start, opts.initial.render)
    margin = None
    which = {"refine": "refined", "initial": "initial", "given": "given"}[stage]
    if not shaded and opts.min_similarity_margin is not None:
        margin = check.margin(pose, opts.initial.render, opts.similarity_shift_px)
    if margin is not None and margin < opts.min_similarity_margin:
        timings["register"] = time.perf_counter() - t0
        reason = (f"the {which} pose does not stand out: its view's local NCC with the photo, {similarity:.3f}, is "
                  f"{margin:+.3f} over the photo shifted {opts.similarity_shift_px} px (need "
                  f"{opts.min_similarity_margin:g}); the photo does not single it out")
        return Registration(False, reason, None, stage, similarity, guess, refinement, note, timings, margin)
    scan = None
    if not shaded and opts.min_ground_gap is not None:
        t1 = time.perf_counter()
        up = guess.up_world if guess is not None else _up(renderer, opts.initial, pose)
        scan = ground_scan(check.view(pose, opts.initial.render), check.photo, np.asarray(up), opts.ground_scan_m,
                           renderer.device, opts.initial.seed)
        timings["ground_scan"] = time.perf_counter() - t1
    gap = scan.gap if scan is not None else None
    timings["register"] = time.perf_counter() - t0
    if gap is not None and gap < opts.min_ground_gap:
        moved = float(np.linalg.norm(scan.rival_offset_world))
        reason = (f"the {which} pose is not the only fit along the ground: with the camera moved {moved:.2f} m "
                  f"its view fits the photo as well (correlation {scan.rival:.3f} against {scan.score:.3f}, need "
                  f"{opts.min_ground_gap:g} less); the photo does not single out its position (a repeating texture, "
                  f"such as paving tiles?)")
        return Registration(False, reason, None, stage, similarity, guess, refinement, note, timings, margin, gap)
    if note:
        log.info("%s", note)
    return Registration(True, None, pose, stage, similarity, guess, refinement, note, timings, margin, gap)


def _up(renderer: Renderer, opts: InitialGuessOptions, pose: Pose) -> np.ndarray:
    """The world's up (3,) as the initial guess would take it, at the pose's camera centre."""
    if opts.up == "z":
        return np.array([0.0, 0.0, 1.0])
    return detect_up(renderer.cloud, pose.centre_world, seed=opts.seed)
