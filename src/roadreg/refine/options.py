"""Options of the refinement (one frozen dataclass, a comment per field)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from roadreg.edges import EDGE_METHODS
from roadreg.errors import InputError
from roadreg.match import MATCHERS
from roadreg.refine.robust import LOSSES
from roadreg.render import RenderOptions


REFINE_METHODS = ("photometric", "edges", "views", "features")
PHOTOMETRIC_AT = ("points", "pixels")
FEATURES_SOLVERS = ("newton", "least_squares")


@dataclass(frozen=True)
class RefineOptions:
    # photometric: the view's texture aligned with the photo (direct alignment); edges: point-to-line on photo
    # edges; views: one PnP on the matches of views rendered around the pose (roadreg.refine.views, for clouds
    # without colour or intensity); features: the view's dense XFeat descriptors aligned with the photo's
    # (roadreg.refine.features). Whole registration of the five textured presets (3 M points, stop 13):
    # photometric 0.029 deg / 0.016 m on average, edges 0.026 deg / 0.016 m; on the 1 M suite's intersection
    # runs edges 0.057 deg against 0.025 (benchmarks/RESULTS.md)
    method: str = "photometric"
    # coarse to fine: (image scale, association radius in px at that scale); each new scale re-renders and
    # re-lifts the edges (a level at the scale of the one before keeps its 3D samples and shrinks the radius)
    levels: tuple[tuple[float, float], ...] = ((0.5, 5.0), (1.0, 4.0), (1.0, 2.5))
    # before `levels`, each of these coarse starts runs from the initial pose; `levels` then start from the pose
    # among their ends and the initial pose whose view resembles the photo most (local NCC at coarse_check_scale).
    # One coarse schedule alone walked away: from the truth the quarter scale's survey shadows took campus 1
    # 1.4 deg off; from 1 deg / 0.5 m straight-road 1 converged only after an eighth scale, campus 1 only with
    # a 15 px radius at a quarter (benchmarks/RESULTS.md). () starts `levels` at the initial pose
    coarse_starts: tuple[tuple[tuple[float, float], ...], ...] = (
        ((0.25, 6.0),), ((0.125, 8.0), (0.25, 6.0)), ((0.25, 15.0), (0.25, 8.0)))
    coarse_check_scale: float = 0.25
    # `levels` for headlight-shaded views (for_shaded_views), which have no NCC choice among coarse starts. No
    # quarter scale: there the shading's structure takes them away from the truth (hku-mlcc from the truth: 0.47
    # deg with one, 0.19 at full scale only); a wide half-scale radius takes 1 deg of start. On hku-mlcc from 1 deg
    # / 0.2 m, three seeds: 19 of 24 rotations closer, mean 0.79 deg, against 12 of 24 and 1.02 deg with the
    # first coarse start before `levels` (benchmarks/RESULTS.md, stop 17)
    shaded_levels: tuple[tuple[float, float], ...] = ((0.5, 8.0), (1.0, 4.0), (1.0, 2.5))
    rounds: int = 5  # re-associations per level at most (stops earlier when the pose stops moving)
    max_normal_angle_deg: float = 25.0  # a photo edge must run within this of the rendered edge's direction
    # the photo's edges in this many direction bins: a sample takes the nearest edge that runs like it, not the
    # nearest edge, which on paving joints and window grids often runs across it (1: one field, no bins)
    direction_bins: int = 12
    # edges from dark to bright and from bright to dark are told apart, which holds where view and photo share
    # their appearance (registration turns it off for headlight-shaded views). From 1 deg / 0.5 m it brought
    # intersection 2 from 2.2 to 0.009 deg and straight-road 1 from 1.4 to 0.050 deg (benchmarks/RESULTS.md)
    edge_polarity: bool = True
    min_straightness: float = 0.6  # a photo edge must be locally straight (1: a clean line, 0: a blob)
    max_samples: int = 5000  # 3D edge samples lifted from the rendered view
    loss: str = "cauchy"  # scipy least_squares robust loss
    f_scale_px: float = 1.0  # its soft inlier scale (px)
    inlier_px: float = 2.0  # residuals under this count as inliers in the report
    # photo and view edge extractor (roadreg.edges): canny, lsd, hed (the shipped HED network) or onnx (the
    # edge network at edge_model, same interface as HED's, e.g. a Segment-Anything boundary model). On hku-mlcc's
    # shaded views from 1 deg / 0.2 m: 38 of 48 rotations back with Canny, 36 with LSD, whose optimum lies nearer
    # the truth (0.21 against 0.37 deg), 16 of 24 with HED (benchmarks/RESULTS.md, stop 18)
    edges: str = "canny"
    edge_model: str | None = None
    # also the render's occluding edges and creases (roadreg.edges.lift). Off: on hku-mlcc's geometry-only views,
    # from 1 deg / 0.2 m with shaded_levels, 17 of 24 rotations came back with them against 19 without, mean 0.81
    # against 0.79 deg (benchmarks/RESULTS.md, stop 18)
    geometric_edges: bool = False
    work_side: int = 1280  # refine at this longer image side at most (px)
    converged_deg: float = 0.002  # a round that moves the pose less than this (and converged_m) ends a stage
    converged_m: float = 0.001
    min_samples: int = 50  # fewer associated samples than this: refinement fails
    seed: int = 0  # of the random subsets of samples (the run is deterministic for a given seed)
    # photometric: (image scale, blur px) coarse to fine
    photometric_levels: tuple[tuple[float, float], ...] = ((0.25, 1.5), (0.5, 1.5), (1.0, 1.0))
    # a second run starts with these levels, the one whose view resembles the photo more is kept: from 1 deg /
    # 0.5 m the heavy blur brought straight-road 1 from 2.4 to 0.02 deg and intersection 2 from 0.23 to 0.01 deg,
    # but drove campus 1 from 0.21 to 1.9 deg (tree shadows); () runs photometric_levels alone
    photometric_wide_start: tuple[tuple[float, float], ...] = ((0.25, 4.0),)
    # the two runs in two threads (the same poses): None runs them so on Warp's CPU device only. The refinement
    # took 9-24 % less time on the 2-core CPU; on an H200 the whole registration 0.93-1.10x (the host work
    # holds the GIL), so CUDA runs them one after the other (benchmarks/RESULTS.md, bench_register_time.py)
    parallel_runs: bool | None = None
    # BLAS threads during the refinement (None: the BLAS library's own count). SciPy's SVDs of 30,000 x 6
    # Jacobians are slower on many threads than on one: on an H100 host's 16 cores the photometric refinement
    # took 3.2 s on one thread against 5.1 s (benchmarks/RESULTS.md). The limit holds for the whole process
    # while a refinement runs; one started while another runs finds it set (roadreg.refine.blas)
    blas_threads: int | None = 1
    photometric_rounds: int = 10  # solves at the finest level at most
    photometric_coarse_rounds: int = 4  # at each level before it
    # the finest level renders and lifts its samples this many times, photometric_rounds split between them:
    # samples lifted at one pose hold the solve back towards it. The 3 M-point suite's mean rotation error:
    # 0.0502 deg with (10 coarse solves, 1 lift), 0.0457 with (10, 2), 0.0473 with (4, 2); (4, 2) is also no
    # slower on the H100 (campus 4.49 s against 4.73 s; (10, 2) 5.6 s) (benchmarks/RESULTS.md)
    photometric_final_lifts: int = 2
    # SciPy ftol = xtol of each solve: SciPy's 1e-8 mostly ran to 20 evaluations; 1e-6 took 45-57 % fewer and
    # ended as close or closer on three scenes from 1 deg / 0.5 m (the lines are re-fixed after each solve)
    photometric_tol: float = 1e-6
    photometric_samples: int = 30000  # 3D samples per level
    # where the samples lie: "points", the cloud points that the view's textured pixels show, each valued where it
    # projects; "pixels", those pixels on their rays. Where the survey is sparser than the pixels a pixel's
    # texture comes from a point up to half the spacing away. From the truth on nine 1 M-point scenes the
    # refinement ended 0.048 deg off on average with points, 0.074 with pixels (benchmarks/RESULTS.md, stop 16)
    photometric_at: str = "points"
    gradient_quantile: float = 0.7  # the view's pixels with a normalised gradient above this quantile
    photometric_f_scale: float = 0.2  # Cauchy scale in normalised intensity (0.5 drifted 0.19-0.24 deg from truth)
    normalise_px: float = 16.0  # local normalisation window at full scale (px), plus 2 px at any scale
    # views: the start pose and views - 1 poses jittered around it, offset and turned by normal draws per camera
    # axis; on hku-mlcc from 1 deg / 0.2 m, mean end error 0.39-0.48 deg with (12, 0.3 m, 3 deg), 0.51-0.55 with
    # (8, 0.15 m, 1.5 deg), 0.47 with 16 of those, 0.61 with 0.05 m / 0.5 deg, 0.49 with 0.5 m / 5 deg
    views: int = 12
    views_jitter_m: float = 0.3
    views_jitter_deg: float = 3.0
    views_matcher: str = "auto"  # photo-to-view matcher (roadreg.match)
    views_ransac_px: float = 8.0  # PnP inlier threshold at a 1280 px working side, scaled with it
    views_min_inliers: int = 100  # the pooled PnP needs this many inliers
    # robust PnP runs on the pooled matches, from other random states; the poses of those with 90 % of the best
    # run's inliers are averaged (roadreg.initial.pnp.solve_pnp). hku-mlcc whole registration, 24 runs: median
    # 0.318 -> 0.239 deg, 0.130 -> 0.114 m against one run (benchmarks/RESULTS.md, stop 20)
    views_pnp_runs: int = 12
    # pooled views whose PnP moves the pose further than views_settle_deg or views_settle_m render their views
    # again around its pose, up to views_rounds rounds in all, until a round moves it less: the pose of the round
    # that settles stands, however far from the start. On hku-mlcc from the truth 6.5-15 deg / 1.4-2 m off, 17 of
    # 24 first rounds ended 0.05-0.61 deg off and one 4.5 deg; rounds from their ends moved them 0.04-0.67 deg and
    # the stray one 4.2 deg (benchmarks/RESULTS.md, stop 30). A first round within the bounds is the only one
    views_settle_deg: float = 2.0
    views_settle_m: float = 0.75
    views_rounds: int = 3
    # the pooled views end with the feature-metric alignment from their pose (when it fails, the PnP's pose
    # stands). On hku-mlcc from 1 deg / 0.2 m, 8 cases x 3 jitter seeds: mean 0.465 -> 0.314 deg, median 0.444 ->
    # 0.280 deg, centres 0.165 -> 0.131 m (benchmarks/RESULTS.md, stop 19)
    views_features: bool = True
    # features: samples on a grid of this step (px at the working size) where the view's descriptors change more
    # than at this quantile of the grid, at most features_samples of them, lifted features_lifts times at most.
    # On the 24 hku-mlcc runs above, 8 lifts ended at a mean of 0.331 deg and a channel scale of 0.1 at 0.316
    # (against 0.314); the network's map at twice the working size at 0.32 instead of 0.21 (probe, seed 0)
    features_stride_px: int = 4
    features_change_quantile: float = 0.5
    features_samples: int = 4000
    features_lifts: int = 4
    features_f_scale: float = 0.2  # robust loss scale of one descriptor channel (unit descriptors of 64 channels)
    features_rounds: int = 15  # linearised solves per lift at most (ends earlier when the pose stops moving)
    # each linearised solve: "newton" (roadreg.refine.robust) or SciPy's "least_squares" (trf), the same minimum;
    # least_squares takes an SVD of the 256,000 x 6 Jacobian at every step, Newton 6 x 6 solves: on hku-mlcc its
    # solves took 13.5 s of a 77 s registration, and with Newton the alignment runs 2.2 times sooner, its ends within
    # the scatter a 0.00006 deg change of start gives least_squares' (benchmarks/RESULTS.md, stop 26)
    features_solver: str = "newton"
    features_max_steps: int = 20  # Newton steps (least_squares: evaluations) of each solve at most
    features_tol: float = 1e-8  # each solve's ftol = xtol, as least_squares reads them
    # a sample whose descriptors place it within this (px) is an inlier (a cell is 8 px); fewer than
    # features_min_inliers of them fails the refinement: on a blank photo 4 % were, by chance; on hku-mlcc's photos
    # 44-50 %, on a shaded view of the cloud itself 97 %
    features_inlier_px: float = 4.0
    features_min_inliers: float = 0.25
    # every method's pose must stay this close to the start, which the initial guess verified: a local refinement
    # that moves further has left the start's basin (from 1 deg / 0.2 m the line features' coarse starts took
    # two single sweeps 13.8 and 15.4 deg off; benchmarks/RESULTS.md, stop 17)
    max_move_deg: float = 5.0
    max_move_m: float = 2.0
    render: RenderOptions = field(default_factory=RenderOptions)

    def __post_init__(self) -> None:
        if self.method not in REFINE_METHODS:
            raise InputError(f"unknown refinement method {self.method!r}; expected one of {', '.join(REFINE_METHODS)}")
        if not (self.max_move_deg > 0 and self.max_move_m > 0):
            raise InputError(f"max_move_deg and max_move_m must be positive, got {self.max_move_deg}, {self.max_move_m}")
        for name, levels in (("photometric_levels", self.photometric_levels),
                             ("photometric_wide_start", self.photometric_wide_start)):
            if any(not (0 < sc <= 1 and b >= 0) for sc, b in levels):
                raise InputError(f"{name} must be (scale in (0, 1], blur >= 0) pairs, got {levels}")
        if self.blas_threads is not None and self.blas_threads < 1:
            raise InputError(f"blas_threads must be >= 1 or None, got {self.blas_threads}")
        if self.photometric_coarse_rounds < 1:
            raise InputError(f"photometric_coarse_rounds must be >= 1, got {self.photometric_coarse_rounds}")
        if not 1 <= self.photometric_final_lifts <= self.photometric_rounds:
            raise InputError(f"photometric_final_lifts must be between 1 and photometric_rounds "
                             f"({self.photometric_rounds}), got {self.photometric_final_lifts}")
        if not self.photometric_tol > 0:
            raise InputError(f"photometric_tol must be > 0, got {self.photometric_tol}")
        if self.photometric_at not in PHOTOMETRIC_AT:
            raise InputError(f"unknown photometric_at {self.photometric_at!r}; expected one of "
                             f"{', '.join(PHOTOMETRIC_AT)}")
        if self.photometric_samples < self.min_samples:
            raise InputError(f"photometric_samples ({self.photometric_samples}) must be at least min_samples "
                             f"({self.min_samples})")
        if not self.photometric_levels:
            raise InputError("photometric_levels needs at least one (scale, blur) level")
        if self.views < 1 or self.views_jitter_m < 0 or self.views_jitter_deg < 0:
            raise InputError(f"need views >= 1 and jitters >= 0, got {self.views} views, "
                             f"{self.views_jitter_m} m, {self.views_jitter_deg} deg")
        if self.views_matcher not in MATCHERS:
            raise InputError(f"unknown matcher {self.views_matcher!r}; expected one of {', '.join(MATCHERS)}")
        if not self.views_ransac_px > 0 or self.views_min_inliers < 6 or self.views_pnp_runs < 1:
            raise InputError(f"need views_ransac_px > 0, views_min_inliers >= 6 (PnP needs them) and views_pnp_runs "
                             f">= 1, got {self.views_ransac_px}, {self.views_min_inliers}, {self.views_pnp_runs}")
        if not (self.views_settle_deg > 0 and self.views_settle_m > 0 and self.views_rounds >= 1):
            raise InputError(f"need views_settle_deg > 0, views_settle_m > 0 and views_rounds >= 1, got "
                             f"{self.views_settle_deg}, {self.views_settle_m}, {self.views_rounds}")
        features_checks = {
            "features_stride_px >= 1": self.features_stride_px >= 1,
            "features_change_quantile in [0, 1)": 0 <= self.features_change_quantile < 1,
            "features_samples >= min_samples": self.features_samples >= self.min_samples,
            "features_lifts, features_rounds and features_max_steps >= 1":
                min(self.features_lifts, self.features_rounds, self.features_max_steps) >= 1,
            "features_f_scale, features_tol and features_inlier_px > 0":
                min(self.features_f_scale, self.features_tol, self.features_inlier_px) > 0,
            "features_min_inliers in [0, 1)": 0 <= self.features_min_inliers < 1,
            f"features_solver in {FEATURES_SOLVERS}": self.features_solver in FEATURES_SOLVERS,
        }
        failed = [rule for rule, ok in features_checks.items() if not ok]
        if failed:
            raise InputError(f"features options: need {'; '.join(failed)}")
        if self.edges not in EDGE_METHODS:
            raise InputError(f"unknown edge extractor {self.edges!r}; expected one of {', '.join(EDGE_METHODS)}")
        if self.edges == "onnx" and self.edge_model is None:
            raise InputError("the onnx edge extractor needs edge_model, the path of its ONNX file")
        if self.edges != "onnx" and self.edge_model is not None:
            raise InputError(f"edge_model {self.edge_model} is read only by the onnx edge extractor, "
                             f"not {self.edges!r}")
        schedules = (("levels", self.levels), ("shaded_levels", self.shaded_levels))
        for name, levels in schedules + tuple(("coarse_starts", c) for c in self.coarse_starts):
            if not levels or any(not (0 < sc <= 1 and r > 0) for sc, r in levels):
                raise InputError(f"{name} must be (scale in (0, 1], radius > 0) pairs, got {levels}")
        if not 0 < self.coarse_check_scale <= 1:
            raise InputError(f"coarse_check_scale must be in (0, 1], got {self.coarse_check_scale}")
        if self.direction_bins < 1:
            raise InputError(f"direction_bins must be >= 1, got {self.direction_bins}")
        if self.loss not in LOSSES:
            raise InputError(f"unknown loss {self.loss!r}; expected one of {', '.join(LOSSES)}")

    def for_shaded_views(self, method: str) -> RefineOptions:
        """These options for the headlight-shaded views of a cloud without colour or intensity, refined by
        `method`: edges without polarity (shading need not follow the photo's brightness) and `shaded_levels`
        without coarse starts, whose NCC choice cannot work there (shaded views score alike at the truth and off
        it)."""
        return dataclasses.replace(self, method=method, edge_polarity=False, coarse_starts=(),
                                   levels=self.shaded_levels)

    def load_models(self) -> None:
        """Load the networks these options name (the edge network of edges hed or onnx with method edges; XFeat
        with method features) once for the process, so that a missing or broken file is reported (ModelError)
        before any other work."""
        if self.method == "edges" and self.edges in ("hed", "onnx"):
            from roadreg.edges.learned import edge_network

            edge_network(self.edge_model if self.edges == "onnx" else None)
        if self.method == "features":
            from roadreg.match.xfeat import XFeatMatcher

            XFeatMatcher()
