"""Refinement alone on synthetic scenes: started at the truth (does it stay?) and 1 deg / 0.5 m off.

    python benchmarks/bench_refine.py --method photometric
    python benchmarks/bench_refine.py --method edges
    python benchmarks/bench_refine.py --method photometric --real hku-mlcc,pjlab-sensorscalib
    python benchmarks/bench_refine.py --method views --real hku-mlcc
    python benchmarks/bench_refine.py --method edges --size 1280x1024 --points 3000000 --samples 5000

Four scenes (intersection 2, straight-road 1, campus 1, plaza 2; 1280x720, 1 M points);
the offset's direction is random with the scene's seed. With --real, the real cases of
those sources instead, each started 1 deg / 0.2 m off its ground truth (the issue's
protocol): does the refinement move back towards it? Prints each run and the means.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from roadreg.io.images import to_gray_float
from roadreg.refine import REFINE_METHODS, RefineOptions, refine
from roadreg.render import Renderer
from roadreg.synth import SynthOptions, generate_scene

from realcases import real_cases

SCENES = (("intersection", 2), ("straight-road", 1), ("campus", 1), ("plaza", 2))


def run(renderer, camera, photo, init, truth, opts, label: str, start: str) -> tuple[float, float]:
    t0 = time.perf_counter()
    r = refine(renderer, camera, photo, init, opts)
    e = (r.pose.rotation_error_deg(truth), r.pose.centre_error_m(truth)) if r.success else (np.nan, np.nan)
    print(f"| {label} | {start} | {init.rotation_error_deg(truth):.2f} deg {init.centre_error_m(truth):.2f} m | "
          f"{e[0]:.3f} deg {e[1]:.3f} m | {r.rms_px:.2f} | {time.perf_counter() - t0:.1f} |", flush=True)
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
    args = ap.parse_args()
    kw = {}
    if args.samples:
        kw = {"max_samples" if args.method == "edges" else "photometric_samples": args.samples}
    opts = RefineOptions(method=args.method, **kw)
    width, height = (int(v) for v in args.size.split("x"))
    errors = []
    if args.real:
        for i, rc in enumerate(real_cases(sources=args.real, device=args.device)):
            d = np.random.default_rng(i).normal(size=6)
            d[:3] *= 0.2 / np.linalg.norm(d[:3])
            d[3:] *= np.radians(1.0) / np.linalg.norm(d[3:])
            errors.append(run(rc.renderer, rc.camera, rc.photo, rc.truth.perturbed(d), rc.truth, opts, rc.case["id"], "1 deg 0.2 m"))
    for preset, seed in ([] if args.real else SCENES):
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
            errors.append(run(renderer, s.camera, photo, init, s.pose, opts, f"{preset} {seed}", start))
    e = np.array(errors)
    print(f"{args.method}: mean {np.nanmean(e[:, 0]):.3f} deg, {np.nanmean(e[:, 1]):.3f} m; "
          f"median {np.nanmedian(e[:, 0]):.3f} deg, {np.nanmedian(e[:, 1]):.3f} m")


if __name__ == "__main__":
    main()
