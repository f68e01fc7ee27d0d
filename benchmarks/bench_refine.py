"""Refinement alone on synthetic scenes: started at the truth (does it stay?) and 1 deg / 0.5 m off.

    python benchmarks/bench_refine.py --method photometric
    python benchmarks/bench_refine.py --method edges
    python benchmarks/bench_refine.py --method photometric --real hku-mlcc,pjlab-sensorscalib
    python benchmarks/bench_refine.py --method views --real hku-mlcc
    python benchmarks/bench_refine.py --method edges --size 1280x1024 --points 3000000 --samples 5000
    python benchmarks/bench_refine.py --method edges --baseline  # also stop 12's line features, same process
    python benchmarks/bench_refine.py --method features --real hku-mlcc --baseline  # also least_squares solves
    python benchmarks/bench_refine.py --scenes campus:3,straight-road:2 --photometric-at pixels

Four scenes by default (intersection 2, straight-road 1, campus 1, plaza 2; --scenes preset:seed,...;
1280x720, 1 M points);
the offset's direction is random with the scene's seed. With --real, the real cases of
those sources instead, each started 1 deg / 0.2 m off its ground truth (the issue's
protocol): does the refinement move back towards it? Prints each run (end error, RMS px, the reported 1-sigma
and the end error in multiples of it, seconds) and the means. With
--baseline, every run is repeated right after with the method's baseline (BASELINES: for edges stop 12's line
features, one coarse-to-fine schedule, nearest edges of any direction and polarity; for features SciPy's
least_squares in each linearised solve, stop 25's) and the two times' median ratio is printed. The machine
yardstick (benchmarks/reference.py) is read before and after the runs, and the median time given in its units.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from roadreg.device import resolve_device
from roadreg.io.images import to_gray_float
from roadreg.refine import REFINE_METHODS, RefineOptions, refine
from roadreg.refine.options import PHOTOMETRIC_AT
from roadreg.render import Renderer
from roadreg.render.values import resolve_appearance
from roadreg.synth import SynthOptions, generate_scene

from realcases import real_cases
from reference import REFERENCE, Yardstick

SCENES = (("intersection", 2), ("straight-road", 1), ("campus", 1), ("plaza", 2))


BASELINES = {  # (label, options changed)
    "edges": ("stop 12", {"levels": ((0.25, 6.0), (0.5, 5.0), (1.0, 4.0), (1.0, 2.5)), "coarse_starts": (),
                          "direction_bins": 1, "edge_polarity": False}),
    "features": ("least_squares", {"features_solver": "least_squares"}),
}


def run(renderer, camera, photo, init, truth, opts, label: str, start: str, times: list | None = None
        ) -> tuple[float, float]:
    t0 = time.perf_counter()
    r = refine(renderer, camera, photo, init, opts)
    elapsed = time.perf_counter() - t0
    if times is not None:
        times.append(elapsed)
    e = (r.pose.rotation_error_deg(truth), r.pose.centre_error_m(truth)) if r.success else (np.nan, np.nan)
    # the reported 1-sigma, and how many of it the error is
    print(f"| {label} | {start} | {init.rotation_error_deg(truth):.2f} deg {init.centre_error_m(truth):.2f} m | "
          f"{e[0]:.3f} deg {e[1]:.3f} m | {r.rms_px:.2f} | {r.sigma_rot_deg:.4f} deg {r.sigma_trans_m:.4f} m "
          f"({e[0] / r.sigma_rot_deg:.1f}x, {e[1] / r.sigma_trans_m:.1f}x) | {elapsed:.1f} |", flush=True)
    return e


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="photometric", choices=REFINE_METHODS)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--real", default="", help="comma-separated real sources instead of the synthetic scenes")
    ap.add_argument("--size", default="1280x720", help="synthetic photo size WxH")
    ap.add_argument("--points", type=int, default=1_000_000, help="synthetic survey points")
    ap.add_argument("--samples", type=int, default=0, help="3D samples (edges: max_samples; photometric: "
                    "photometric_samples); 0: the options' default")
    ap.add_argument("--baseline", action="store_true", help=f"also run the baseline of {', '.join(BASELINES)}")
    ap.add_argument("--scenes", default=",".join(f"{p}:{s}" for p, s in SCENES), help="synthetic preset:seed,...")
    ap.add_argument("--photometric-at", default=RefineOptions.photometric_at, choices=PHOTOMETRIC_AT,
                    help="photometric samples at the cloud points the view shows or at its pixels")
    ap.add_argument("--reference", type=Path, default=REFERENCE, help="the reference renderer (machine yardstick)")
    args = ap.parse_args()
    yardstick = Yardstick(resolve_device(args.device), args.reference)
    kw = {}
    if args.samples:
        kw = {"max_samples" if args.method == "edges" else "photometric_samples": args.samples}
    opts = RefineOptions(method=args.method, photometric_at=args.photometric_at, **kw)
    base_label, changes = BASELINES.get(args.method, ("", {}))
    base = dataclasses.replace(opts, **changes) if args.baseline and changes else None
    times, base_times, base_errors = [], [], []
    width, height = (int(v) for v in args.size.split("x"))
    errors = []
    if args.real:
        for i, rc in enumerate(real_cases(sources=args.real, device=args.device)):
            d = np.random.default_rng(i).normal(size=6)
            d[:3] *= 0.2 / np.linalg.norm(d[:3])
            d[3:] *= np.radians(1.0) / np.linalg.norm(d[3:])
            init = rc.truth.perturbed(d)
            # as registration refines them: clouds without colour or intensity with the options for shaded views
            shaded = resolve_appearance(rc.renderer.cloud, opts.render.appearance) not in ("rgb", "intensity")
            for o, errs, ts, label in ((opts, errors, times, rc.case["id"]),
                                       (base, base_errors, base_times, rc.case["id"] + f" ({base_label})")):
                if o is not None:
                    o = o.for_shaded_views(o.method) if shaded else o
                    errs.append(run(rc.renderer, rc.camera, rc.photo, init, rc.truth, o, label, "1 deg 0.2 m", ts))
    scenes = [(name, int(seed)) for name, seed in (item.split(":") for item in args.scenes.split(","))]
    for preset, seed in ([] if args.real else scenes):
        s = generate_scene(preset, seed, SynthOptions(width=width, height=height, points=args.points))
        renderer = Renderer(s.cloud, device=args.device)
        photo = to_gray_float(s.image_bgr)
        rng = np.random.default_rng(seed)
        for start in ("truth", "off"):
            init = s.pose
            if start == "off":
                d = rng.normal(size=6)
                d[:3] *= 0.5 / np.linalg.norm(d[:3])
                d[3:] *= np.radians(1.0) / np.linalg.norm(d[3:])
                init = s.pose.perturbed(d)
            errors.append(run(renderer, s.camera, photo, init, s.pose, opts, f"{preset} {seed}", start, times))
            if base is not None:
                base_errors.append(run(renderer, s.camera, photo, init, s.pose, base, f"{preset} {seed} ({base_label})",
                                       start, base_times))
    yardstick.read_again()
    for label, errs in ((args.method, errors), (base_label, base_errors)):
        if errs:
            e = np.array(errs)
            print(f"{label}: mean {np.nanmean(e[:, 0]):.3f} deg, {np.nanmean(e[:, 1]):.3f} m; "
                  f"median {np.nanmedian(e[:, 0]):.3f} deg, {np.nanmedian(e[:, 1]):.3f} m")
    if base_times:
        print(f"time: median {np.median(times):.1f} s against {np.median(base_times):.1f} s "
              f"({np.median(np.array(times) / np.array(base_times)):.2f}x, median of the per-run ratios)")
    print(f"time: median {np.median(times):.2f} s a run, {np.median(times) / yardstick.mean_s:.2f} yardsticks")
    print(yardstick.line())


if __name__ == "__main__":
    main()
