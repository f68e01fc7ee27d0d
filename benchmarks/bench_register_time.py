"""Whole-registration time of two ways to do the same work, in one process: the initial guess's views one
at a time vs in threads (--compare views), the photometric refinement's two runs one after the other vs
in two threads (--compare refine), the refinement on the BLAS library's own threads vs one (--compare blas),
or the photometric schedule of stop 9 (10 solves a level, the finest lifted once) vs the current one (4 solves
a coarse level, the finest lifted twice; --compare schedule: other poses, both errors), the photometric
samples at the view's pixels vs at the cloud points they show (--compare samples: other poses, both errors),
or on the CPU the renderer's per-pixel kernels and z-buffer in one launch each vs in row bands and ranges of
points on every core (--compare bands),
or onnxruntime's idle intra-op threads spinning (its default, kept) vs not (--compare spinning),
or the initial guess's views that run beside the one that settles its sweep left to run to their end (stop 30) vs
stopped at their next step (--compare settle), or the initial guess's default threads (the cores, 8 at most) vs 16
(--compare guess-threads), or registration without the test that the pose's view resembles the photo clearly
better than the photo shifted 12 px (as before stop 33) vs with it (--compare margin: five correlations on the view
the similarity was scored on, or one render where the refinement scored it), or without the ground scan (as
before stop 35) vs with it (--compare ground-scan).

    python benchmarks/bench_register_time.py --device cuda --reps 3
    python benchmarks/bench_register_time.py --device cpu --presets campus --reps 2 --compare refine
    python benchmarks/bench_register_time.py --device cuda --reps 3 --compare blas
    python benchmarks/bench_register_time.py --device cuda --reps 3 --compare schedule
    python benchmarks/bench_register_time.py --device cpu --presets campus,straight-road --compare bands
    python benchmarks/bench_register_time.py --device cpu --reps 2 --compare samples
    python benchmarks/bench_register_time.py --device cpu --presets intersection,campus --reps 3 --compare spinning
    python benchmarks/bench_register_time.py --device cpu --reps 3 --compare settle
    python benchmarks/bench_register_time.py --device cuda --reps 3 --compare guess-threads
    python benchmarks/bench_register_time.py --device cpu --reps 3 --compare margin
    python benchmarks/bench_register_time.py --device cuda --reps 3 --compare ground-scan

Seed 1 of each preset at 1280x1024 against 3 M points (the issue's size), from the
scene's rough position. Both variants run in the same process, alternating, after one
warm-up registration (kernel loads, the matcher's session); the poses must agree, since
the threads change nothing but the order of work (BLAS threads: within 1e-9, their sums may be
ordered differently); the schedules and the samples change the work, so there the error column shows
both. Prints each run, a table of medians and the machine yardstick (benchmarks/reference.py) read before
and after the runs.
"""
from __future__ import annotations

import argparse
import contextlib
import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from roadreg.device import resolve_device
from roadreg.io.images import to_gray_float
from roadreg.pipeline import RegisterOptions, register
from roadreg.render import Renderer
from roadreg.synth import SynthOptions, generate_scene

from reference import REFERENCE, Yardstick


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--presets", default="intersection,straight-road,plaza,campus")
    ap.add_argument("--reps", type=int, default=2, help="runs of each variant per scene")
    ap.add_argument("--points", type=int, default=3_000_000)
    ap.add_argument("--size", default="1280x1024")
    ap.add_argument("--compare", default="views",
                    choices=("views", "guess-threads", "refine", "blas", "schedule", "samples", "bands", "spinning",
                             "settle", "margin", "ground-scan"))
    ap.add_argument("--reference", type=Path, default=REFERENCE, help="the reference renderer (machine yardstick)")
    args = ap.parse_args()
    device = resolve_device(args.device)
    width, height = (int(v) for v in args.size.split("x"))
    variants = _variants(args.compare)
    rows, warm = [], False
    yardstick = Yardstick(device, args.reference)
    for preset in args.presets.split(","):
        s = generate_scene(preset, 1, SynthOptions(width=width, height=height, points=args.points, device=device))
        by_threads = {threads: Renderer(s.cloud, device=device, cpu_threads=threads)
                      for threads in {threads for _, threads, _ in variants.values()}}
        renderers = {name: by_threads[threads] for name, (_, threads, _) in variants.items()}
        renderer = next(iter(renderers.values()))
        photo = to_gray_float(s.image_bgr)
        if not warm:
            register(renderer, s.camera, photo, s.rough_position_world, RegisterOptions())
            warm = True
        times: dict[str, list[float]] = {name: [] for name in variants}
        poses, errors = {}, {}
        for _ in range(args.reps):
            for name, (opts, _, context) in variants.items():
                with context():
                    t0 = time.perf_counter()
                    reg = register(renderers[name], s.camera, photo, s.rough_position_world, opts)
                    times[name].append(time.perf_counter() - t0)
                poses[name] = reg.pose.T_cam_from_world if reg.success else None
                err = (f"{reg.pose.rotation_error_deg(s.pose):.3f} deg / {reg.pose.centre_error_m(s.pose):.3f} m"
                       if reg.success else "failed")
                errors[name] = err
                print(f"{preset} 1, {name}: {times[name][-1]:.2f} s, {err if reg.success else reg.reason}, "
                      + ", ".join(f"{k} {v:.2f} s" for k, v in reg.timings_s.items()), flush=True)
        a, b = poses.values()
        same = (a is None and b is None) or (a is not None and b is not None and np.allclose(a, b, atol=1e-9))
        t_first, t_second = (statistics.median(times[name]) for name in variants)
        error = errors[next(iter(variants))] if same else " vs ".join(errors.values())
        rows.append(f"| {preset} 1 | {t_first:.2f} | {t_second:.2f} | {t_first / t_second:.2f}x | "
                    f"{'yes' if same else 'NO'} | {error} |")
    yardstick.read_again()
    first, second = variants
    print(f"\n{device}, medians of {args.reps} runs each, {args.size} / {args.points:,} points")
    print(f"| scene | {first} s | {second} s | ratio | same pose | error |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))
    print(yardstick.line())


def _variants(compare: str) -> dict[str, tuple[RegisterOptions, int | None, Callable]]:
    """Two variants by name: their options, the renderer's cpu_threads and the context each run is made in."""
    same = contextlib.nullcontext
    if compare == "bands":
        return {"one launch": (RegisterOptions(), 1, same), "row bands": (RegisterOptions(), None, same)}
    if compare == "spinning":
        return {"threads spin (default)": (RegisterOptions(), None, same),
                "no spinning": (RegisterOptions(), None, _onnx_without_spinning)}
    if compare == "settle":
        return {"views run to their end": (RegisterOptions(), None, _views_run_to_their_end),
                "views stopped (default)": (RegisterOptions(), None, same)}
    return {name: (opts, None, same) for name, opts in _option_variants(compare).items()}


@contextlib.contextmanager
def _views_run_to_their_end():
    """The initial guess as at stop 30: views running when an earlier one settles the sweep finish their work."""
    import roadreg.initial.search as search

    shipped = search._unless_settled
    search._unless_settled = lambda settled: None
    try:
        yield
    finally:
        search._unless_settled = shipped


@contextlib.contextmanager
def _onnx_without_spinning():
    """Sessions made inside do not spin their idle intra-op threads (onnxruntime's default, which roadreg keeps,
    is to spin)."""
    import onnxruntime as ort

    default = ort.SessionOptions

    class NoSpinning(default):
        def __init__(self) -> None:
            super().__init__()
            self.add_session_config_entry("session.intra_op.allow_spinning", "0")

    ort.SessionOptions = NoSpinning
    try:
        yield
    finally:
        ort.SessionOptions = default


# the initial guess's view threads compared: name -> InitialGuessOptions.threads
GUESS_THREADS = {"views": (("views one at a time", 1), ("views in threads", None)),
                 "guess-threads": (("cores, 8 at most (default)", None), ("16 threads", 16))}


def _option_variants(compare: str) -> dict[str, RegisterOptions]:
    """The two registration options compared by `compare` (views, guess-threads, blas, schedule, margin,
    ground-scan, samples or refine)."""
    base = RegisterOptions()
    if compare in GUESS_THREADS:
        return {name: replace(base, initial=replace(base.initial, threads=threads))
                for name, threads in GUESS_THREADS[compare]}
    if compare == "blas":
        return {name: replace(base, refine=replace(base.refine, blas_threads=n))
                for name, n in (("BLAS's own threads", None), ("one BLAS thread", 1))}
    if compare == "schedule":
        return {"stop 9 schedule": replace(base, refine=replace(base.refine, photometric_coarse_rounds=10,
                                                                 photometric_final_lifts=1)),
                "current schedule": base}
    if compare == "margin":
        return {"no margin test (stop 32)": replace(base, min_similarity_margin=None), "margin test (default)": base}
    if compare == "ground-scan":
        return {"no ground scan (stop 34)": replace(base, min_ground_gap=None), "ground scan (default)": base}
    if compare == "samples":
        return {"samples at pixels": replace(base, refine=replace(base.refine, photometric_at="pixels")),
                "samples at points": base}
    return {name: replace(base, refine=replace(base.refine, parallel_runs=par))
            for name, par in (("one after the other", False), ("two threads", True))}


if __name__ == "__main__":
    main()
