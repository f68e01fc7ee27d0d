"""The initial guess: virtual cameras at the rough position, matching, PnP, re-rendering, verification."""
from __future__ import annotations

import dataclasses
import logging
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from roadreg.camera import Camera
from roadreg.initial.options import InitialGuessOptions
from roadreg.initial.pnp import PnPResult, match_view, solve_pnp
from roadreg.initial.up import detect_up
from roadreg.match import make_matcher
from roadreg.pose import Pose
from roadreg.render import Renderer, RenderResult
from roadreg.render.values import resolve_appearance
from roadreg.similarity import local_ncc

log = logging.getLogger(__name__)
POOL_WITHIN = (2.0, 1.0)  # deg, m: the hypotheses pooled with the chosen one, and how far the pooled pose may move


@dataclass(frozen=True)
class Candidate:
    pnp: PnPResult
    similarity: float  # local NCC of the view rendered at pnp.pose with the photo
    source: str  # which hypothesis it came from, for the log
    uv_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # the photo pixels PnP was solved on
    xyz_world: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # and the world points they matched


@dataclass(frozen=True)
class InitialGuess:
    success: bool
    reason: str | None  # why it failed, one sentence; None on success
    pose: Pose | None  # T_cam_from_world; None on failure
    inliers: int = 0
    spread: float = 0.0
    rmse_px: float = float("inf")  # at the working size
    similarity: float = 0.0
    up_world: tuple[float, float, float] = (0.0, 0.0, 1.0)
    strategy: str = ""  # "yaw-sweep", "yaw-sweep+finer" or "score-search"
    timings_s: dict = field(default_factory=dict)
    tried: int = 0  # views rendered and matched
    rejected_pose: Pose | None = None  # on failure, the best pose that did not pass: diagnostics only, never a result


class _Context:
    """What every hypothesis needs: the working camera and photo, matcher, photo features, renderer, and the
    threads that evaluate hypotheses (rendering, the matcher's network, OpenCV's PnP release the GIL)."""

    def __init__(self, renderer: Renderer, camera: Camera, photo_gray: np.ndarray, opts: InitialGuessOptions,
                 pool: Executor):
        self.photo, self.camera = camera.fit_image(photo_gray.astype(np.float32), opts.work_side)
        self.renderer = renderer
        self.opts = opts
        self.matcher = make_matcher(opts.matcher)
        self.photo_features = self.matcher.features(self.photo)
        self.shaded = resolve_appearance(renderer.cloud, opts.render.appearance) not in ("rgb", "intensity")
        self.pool = pool
        self.tried = 0
        self._lock = threading.Lock()
        self._polished: dict[int, tuple[Candidate, Candidate]] = {}  # id(hypothesis) -> (it, its polished form)

    def _match_view(self, pose: Pose, source: str,
                    settled: threading.Event | None = None) -> tuple[Candidate, RenderResult]:
        """Render at `pose`, match to the photo, solve PnP: (the candidate, not yet scored by similarity; the view).
        Raises _Settled between these steps once `settled` is set."""
        view = self.renderer.render(self.camera, pose, self.opts.render)
        _unless_settled(settled)
        uv, xyz = match_view(view, self.matcher, self.photo_features)
        with self._lock:
            self.tried += 1
        _unless_settled(settled)
        pnp = solve_pnp(uv, xyz, self.camera, self.renderer.cloud.origin, self.opts.ransac_px)
        return Candidate(pnp, 0.0, source, uv, xyz), view

    def evaluate(self, pose: Pose, source: str, settled: threading.Event | None = None) -> Candidate:
        """A hypothesis at `pose`, not yet scored by similarity."""
        return self._match_view(pose, source, settled)[0]

    def evaluate_all(self, hypotheses: list[tuple[Pose, str]],
                     stop: Callable[[Candidate], bool] | None = None) -> list[Candidate]:
        """The hypotheses evaluated in the pool, in order; with `stop`, up to the first candidate it accepts
        (the same list as evaluating one at a time and stopping there). Views still running then stop at their
        next step, so that their threads go to what follows. A view that raises cancels the views after it at
        once, not when its turn in the order comes."""
        settled = threading.Event()
        futures = [self.pool.submit(self.evaluate, pose, name, settled) for pose, name in hypotheses]
        for i, future in enumerate(futures):
            future.add_done_callback(lambda done, later=futures[i + 1:]: _cancel_if_failed(done, later))
        out = []
        try:
            for future in futures:
                out.append(future.result())
                if stop is not None and stop(out[-1]):
                    break
        finally:  # also on an error: views not yet started are dropped, not waited for
            settled.set()
            for future in futures:
                future.cancel()
        return out

    def similarity(self, view) -> float:
        return local_ncc(view.gray, self.photo, view.valid)

    def polish(self, cand: Candidate) -> Candidate:
        """Re-render at the estimate and match again while the inlier count grows (the paper's second pass);
        the similarity is that of the view rendered at the pose kept. Each hypothesis is polished once: the
        sweep's best come back in the finer yaws' and the score search's choices."""
        with self._lock:
            done = self._polished.get(id(cand))
        if done is None:
            done = cand, self._polish(cand)  # the hypothesis is kept too, so that its id is not reused
            with self._lock:
                self._polished[id(cand)] = done
        return done[1]

    def _polish(self, cand: Candidate) -> Candidate:
        for k in range(self.opts.rounds):
            again, view = self._match_view(cand.pnp.pose, f"{cand.source}/round{k + 1}")  # the view shows cand.pnp.pose
            if not again.pnp.success or again.pnp.inliers <= cand.pnp.inliers:
                return dataclasses.replace(cand, similarity=self.similarity(view))
            cand = again
        return self.scored(cand)

    def scored(self, cand: Candidate) -> Candidate:
        """`cand` with the similarity of the view rendered at its pose."""
        view = self.renderer.render(self.camera, cand.pnp.pose, self.opts.render)
        return dataclasses.replace(cand, similarity=self.similarity(view))

    def pooled(self, best: Candidate, hypotheses: list[Candidate]) -> Candidate:
        """One PnP on the pairs of `best` and of every hypothesis whose own pose lies within 2 deg / 1 m of it:
        the pooled pose, when it stays that near `best` with more inliers, else `best`. (Each view's pairs lean
        towards the pose it was rendered at: on hku-mlcc, pooling views up to 4.5 deg away from a 0.8 deg pose
        gave 5.2 deg, the far view's side.)"""
        agree = [h for h in hypotheses if not _differs(h.pnp.pose, best.pnp.pose, *POOL_WITHIN)]
        uv = np.concatenate([best.uv_px] + [h.uv_px for h in agree])
        xyz = np.concatenate([best.xyz_world] + [h.xyz_world for h in agree])
        pnp = solve_pnp(uv, xyz, self.camera, self.renderer.cloud.origin, self.opts.ransac_px)
        if not pnp.success or pnp.inliers <= best.pnp.inliers or _differs(pnp.pose, best.pnp.pose, *POOL_WITHIN):
            return best
        return self.scored(Candidate(pnp, 0.0, f"{best.source}+{len(agree)} pooled", uv, xyz))


class _Settled(Exception):
    """Raised in a view whose sweep an earlier view has settled: nobody will read its result."""


def _unless_settled(settled: threading.Event | None) -> None:
    if settled is not None and settled.is_set():
        raise _Settled


def _cancel_if_failed(done: Future, later: list[Future]) -> None:
    if not done.cancelled() and done.exception() is not None:
        for future in later:
            future.cancel()


def _plausible(pnp: PnPResult, position: np.ndarray, up: np.ndarray, opts: InitialGuessOptions) -> str | None:
    """Why a PnP pose cannot be the camera (None if it can)."""
    if not pnp.success:
        return pnp.reason
    offset = float(np.linalg.norm(pnp.pose.centre_world - position))
    if offset > opts.max_centre_offset_m:
        return f"the PnP camera centre is {offset:.1f} m from the rough position (more than {opts.max_centre_offset_m} m)"
    _, _, roll = pnp.pose.heading(up)
    if abs(roll) > opts.max_roll_deg:
        return f"the PnP pose has {roll:.0f} deg of roll (roadside cameras hang level)"
    return None


def _verdict(c: Candidate, opts: InitialGuessOptions, shaded: bool, agreeing: int) -> str | None:
    """Why the polished candidate `c` is not verified (None if it is); `agreeing` counts the hypotheses whose own
    PnP poses lie near its pose."""
    p = c.pnp
    if p.inliers < opts.min_inliers:
        return f"only {p.inliers} PnP inliers (need {opts.min_inliers})"
    if p.spread < opts.min_spread:
        return f"the inliers cover {p.spread:.1%} of the image (need {opts.min_spread:.0%})"
    if p.rmse_px > opts.max_rmse_px:
        return f"inlier reprojection RMS {p.rmse_px:.1f} px (allowed {opts.max_rmse_px})"
    if shaded and agreeing < opts.min_agreeing_shaded:
        return (f"only {agreeing} of the views matched lead to this pose (need {opts.min_agreeing_shaded}); the "
                f"shaded views of a cloud without colour or intensity cannot be checked against the photo")
    if not shaded and c.similarity < opts.min_similarity:
        return (f"the view rendered at the pose does not resemble the photo (local NCC {c.similarity:.2f} < "
                f"{opts.min_similarity})")
    return None


def _agreeing(pose: Pose, hypotheses: list[Candidate]) -> int:
    """How many hypotheses' PnP poses lie within 5 deg / 2 m of `pose`."""
    return sum(not _differs(h.pnp.pose, pose) for h in hypotheses)


def _clearly_right(c: Candidate, position: np.ndarray, up: np.ndarray, opts: InitialGuessOptions) -> bool:
    """A first-pass view so well matched that the remaining views need not be tried."""
    p = c.pnp
    return (0 < opts.early_stop_inliers <= p.inliers and p.spread >= opts.min_spread and p.rmse_px <= opts.max_rmse_px
            and _plausible(p, position, up, opts) is None)


def _differs(a: Pose, b: Pose, max_deg: float = 5.0, max_m: float = 2.0) -> bool:
    return a.rotation_error_deg(b) > max_deg or a.centre_error_m(b) > max_m


def view_angles(camera: Camera, opts: InitialGuessOptions) -> tuple[np.ndarray, tuple[float, ...]]:
    """The sweep's yaws (deg, over 360) and downward pitches (deg): opts.yaws and opts.pitches_deg; with
    opts.view_step_fov, more where the camera's field of view is too narrow for neighbouring views to overlap,
    their angles at most that fraction of it apart (the pitches then spread evenly over opts.pitch_span_deg)."""
    pitches = opts.pitches_deg
    if opts.view_step_fov is None:
        return np.arange(opts.yaws) * 360.0 / opts.yaws, pitches
    hfov, vfov = (2.0 * np.degrees(np.arctan(0.5 * side / f)) for side, f in
                  ((camera.width, camera.fx), (camera.height, camera.fy)))
    n_yaws = max(opts.yaws, int(np.ceil(360.0 / (opts.view_step_fov * hfov) - 1e-9)))
    low, high = opts.pitch_span_deg
    n_pitches = int(np.ceil((high - low) / (opts.view_step_fov * vfov) - 1e-9))
    if n_pitches > len(pitches):
        step = (high - low) / n_pitches
        pitches = tuple(float(low + (i + 0.5) * step) for i in range(n_pitches))
    return np.arange(n_yaws) * 360.0 / n_yaws, pitches


def _hypotheses(position: np.ndarray, up: np.ndarray, yaws: np.ndarray, pitches) -> list[tuple[Pose, str]]:
    return [(Pose.from_heading(position, float(y), float(p), 0.0, up), f"yaw {y:.0f} pitch {p:.0f}")
            for y in yaws for p in pitches]


def _finer(firsts: list[Candidate], yaws: np.ndarray, pitches: tuple[float, ...], position: np.ndarray,
           up: np.ndarray, opts: InitialGuessOptions) -> list[tuple[Pose, str]]:
    """The yaws halfway between the sweep's, on both sides of its best-supported views (by inliers)."""
    half = 180.0 / len(yaws)
    ranked = sorted(range(len(firsts)), key=lambda i: firsts[i].pnp.inliers, reverse=True)
    best_yaws = []
    for i in ranked:
        yaw = float(yaws[i // len(pitches)])
        if yaw not in best_yaws:
            best_yaws.append(yaw)
        if len(best_yaws) == opts.candidates:
            break
    new_yaws = sorted({round((y + sign * half) % 360.0, 6) for y in best_yaws for sign in (-1, 1)})
    return _hypotheses(position, up, np.array(new_yaws), pitches)


def _score_search(ctx: _Context, position: np.ndarray, up: np.ndarray) -> list[tuple[Pose, str]]:
    """The few headings (of 36 x 6) whose low-resolution renders correlate best with the photo, rendered in the
    context's threads."""
    photo, cam = ctx.camera.fit_image(ctx.photo, 240)
    poses = _hypotheses(position, up, np.arange(0.0, 360.0, 10.0), (5.0, 10.0, 15.0, 20.0, 25.0, 30.0))

    def score(pose: Pose) -> float:
        view = ctx.renderer.render(cam, pose, ctx.opts.render)
        return local_ncc(view.gray, photo, view.valid, blur_px=1.0, window_px=4.0)

    scores = list(ctx.pool.map(score, [p for p, _ in poses]))
    best = np.argsort(scores)[::-1][: ctx.opts.candidates]
    return [(poses[i][0], f"score-search {poses[i][1]} (NCC {scores[i]:.2f})") for i in best]


def initial_guess(renderer: Renderer, camera: Camera, photo_gray: np.ndarray, position_world: np.ndarray,
                  options: InitialGuessOptions | None = None) -> InitialGuess:
    """A camera pose from a rough position (world frame) and the photo (H, W) float gray in [0, 1].

    Succeeds only when the evidence holds: enough well-spread PnP inliers with a small reprojection
    error, a re-render that resembles the photo, a level camera near the position, and no second,
    different pose nearly as well supported.
    """
    opts = options or InitialGuessOptions()
    t0 = time.perf_counter()
    position = np.asarray(position_world, np.float64)
    up = np.array([0.0, 0.0, 1.0]) if opts.up == "z" else detect_up(renderer.cloud, position, seed=opts.seed)
    threads = opts.threads or min(8, os.cpu_count() or 1)
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="roadreg-view") as pool:
        ctx = _Context(renderer, camera, photo_gray, opts, pool)
        yaws, pitches = view_angles(camera, opts)
        strategy = "yaw-sweep"
        firsts = ctx.evaluate_all(_hypotheses(position, up, yaws, pitches),
                                  stop=lambda c: _clearly_right(c, position, up, opts))
        result = _choose(ctx, firsts, position, up)
        if not result[0] and opts.finer_yaws:
            strategy = "yaw-sweep+finer"
            firsts += ctx.evaluate_all(_finer(firsts, yaws, pitches, position, up, opts))
            result = _choose(ctx, firsts, position, up)
        if not result[0] and opts.score_search:
            strategy = "score-search"
            seeds = ctx.evaluate_all(_score_search(ctx, position, up))
            result = _choose(ctx, firsts + seeds, position, up)
    ok, reason, best = result
    timings = {"initial_guess": time.perf_counter() - t0}
    common = {"up_world": tuple(float(v) for v in up), "strategy": strategy, "timings_s": timings, "tried": ctx.tried}
    if best is None:
        return InitialGuess(False, reason, None, **common)
    p = best.pnp
    log.info("initial guess (%s, %d views): %s, %d inliers, spread %.2f, RMS %.2f px, NCC %.2f", strategy, ctx.tried,
             "accepted" if ok else f"rejected: {reason}", p.inliers, p.spread, p.rmse_px, best.similarity)
    return InitialGuess(ok, reason, p.pose if ok else None, p.inliers, p.spread, p.rmse_px, best.similarity, **common,
                        rejected_pose=None if ok else p.pose)


def _choose(ctx: _Context, cands: list[Candidate], position: np.ndarray, up: np.ndarray):
    """(success, reason, best candidate): polish the most supported plausible hypotheses, then verify."""
    opts = ctx.opts
    reasons = [_plausible(c.pnp, position, up, opts) for c in cands]
    plausible = [c for c, r in zip(cands, reasons) if r is None]
    if not plausible:
        return False, "no rendered view matched the photo well enough for a pose: " + (reasons[0] if reasons else "no matches"), None
    plausible.sort(key=lambda c: c.pnp.inliers, reverse=True)
    polished = [p for p in ctx.pool.map(ctx.polish, plausible[: opts.candidates])
                if _plausible(p.pnp, position, up, opts) is None]
    if not polished:
        return False, "re-rendering at the best estimates did not keep a plausible pose", None
    verdicts = {id(c): _verdict(c, opts, ctx.shaded, _agreeing(c.pnp.pose, plausible)) for c in polished}
    # shaded views score about the same NCC at right and wrong poses, so there the inliers alone rank
    polished.sort(key=lambda c: (verdicts[id(c)] is None, c.pnp.inliers * (1.0 if ctx.shaded else max(c.similarity, 0.0))),
                  reverse=True)
    best = polished[0]
    if verdicts[id(best)] is not None:
        return False, verdicts[id(best)], best
    rivals = [c for c in polished[1:] if _differs(c.pnp.pose, best.pnp.pose) and verdicts[id(c)] is None]
    if rivals and rivals[0].pnp.inliers >= opts.ambiguity * best.pnp.inliers:
        return False, (f"ambiguous: two different poses are supported by {best.pnp.inliers} and "
                       f"{rivals[0].pnp.inliers} inliers"), best
    if ctx.shaded:  # there one view's PnP scatters by a degree or more; the agreeing views' pairs together less
        pooled = ctx.pooled(best, plausible)
        if _plausible(pooled.pnp, position, up, opts) is None:
            best = pooled
    return True, None, best
