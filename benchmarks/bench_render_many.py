"""Bulk re-rendering: `Renderer.render_many` over the poses of a pooled-views round (12 jittered poses around the
truth of hku-mlcc's first case, 1280x1024, shaded from geometry), with 1, 2 or 3 renders in flight, the counts
alternating in one process after a warm-up. Prints each count's median, the views' checksum (which must agree
between counts) and the machine yardstick (benchmarks/reference.py).

    python benchmarks/bench_render_many.py --device cpu --reps 3
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from roadreg.refine import RefineOptions
from roadreg.refine.views import jittered_poses

from realcases import REALDATA, real_cases
from reference import REFERENCE, Yardstick


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--views", type=int, default=RefineOptions.views)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--in-flight", default="1,2,3")
    ap.add_argument("--realdata", type=Path, default=REALDATA)
    ap.add_argument("--reference", type=Path, default=REFERENCE, help="the reference renderer (machine yardstick)")
    args = ap.parse_args()
    counts = [int(n) for n in args.in_flight.split(",")]
    rc = next(real_cases(args.realdata, "hku-mlcc", args.device))
    yardstick = Yardstick(rc.renderer.device, args.reference)
    poses = jittered_poses(rc.truth, args.views, RefineOptions.views_jitter_m, RefineOptions.views_jitter_deg, 0)
    list(rc.renderer.render_many(rc.camera, poses[:2]))
    times: dict[int, list[float]] = {n: [] for n in counts}
    sums: dict[int, float] = {}
    for _ in range(args.reps):
        for n in counts:
            t0 = time.perf_counter()
            sums[n] = float(sum(np.sum(view.gray, dtype=np.float64) for view in
                                rc.renderer.render_many(rc.camera, poses, in_flight=n)))
            times[n].append(time.perf_counter() - t0)
    yardstick.read_again()
    first = statistics.median(times[counts[0]])
    print(f"\n{rc.renderer.device}, {rc.case['id']}, {args.views} views at {rc.camera.width}x{rc.camera.height}, "
          f"medians of {args.reps}")
    print(f"| in flight | s | against {counts[0]} | gray checksum |")
    print("|---|---|---|---|")
    for n in counts:
        median = statistics.median(times[n])
        print(f"| {n} | {median:.2f} | {first / median:.2f}x | {sums[n]:.6f} |")
    print(yardstick.line())


if __name__ == "__main__":
    main()
