"""Initial-guess accuracy and time on synthetic scenes and on the real cases of ../shared/realdata.

    python benchmarks/bench_initial.py synth --presets intersection,straight-road --seeds 1,2,3 [--offsets 3]
    python benchmarks/bench_initial.py real --positions 0,1,2 [--sources hku-mlcc] [--pitches 0,12] [--yaws 16] [--work-side 400]

Per run: rotation error (deg), centre error (m), success as reported, and whether the
pose is within 5 deg / 2 m and 1 deg / 0.5 m. A reported success outside 5 deg / 2 m
is counted as a wrong pose.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from roadreg.camera import Camera
from roadreg.initial import InitialGuessOptions, initial_guess
from roadreg.io.images import to_gray_float
from roadreg.pose import Pose
from roadreg.render import Renderer
from roadreg.synth import SynthOptions, generate_scene

from realcases import REALDATA, real_cases



def run_one(renderer: Renderer, camera: Camera, photo: np.ndarray, position: np.ndarray, truth: Pose,
            opts: InitialGuessOptions) -> dict:
    t0 = time.perf_counter()
    g = initial_guess(renderer, camera, photo, position, opts)
    row = {"success": g.success, "reason": g.reason, "time_s": time.perf_counter() - t0, "strategy": g.strategy,
           "inliers": g.inliers}
    if g.pose is not None:
        row["rot_deg"] = g.pose.rotation_error_deg(truth)
        row["centre_m"] = g.pose.centre_error_m(truth)
    elif g.rejected_pose is not None:  # was the refusal right? (the pose is never used)
        row["rejected_rot_deg"] = g.rejected_pose.rotation_error_deg(truth)
        row["rejected_centre_m"] = g.rejected_pose.centre_error_m(truth)
    return row


def summarise(label: str, rows: list[dict]) -> None:
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    w5 = sum(r["success"] and r["rot_deg"] < 5 and r["centre_m"] < 2 for r in rows)
    w1 = sum(r["success"] and r["rot_deg"] < 1 and r["centre_m"] < 0.5 for r in rows)
    wrong = sum(r["success"] and not (r["rot_deg"] < 5 and r["centre_m"] < 2) for r in rows)
    med = lambda k: statistics.median(r[k] for r in ok) if ok else float("nan")
    print(f"| {label} | {n} | {len(ok)} | {w5} | {w1} | {wrong} | {med('rot_deg'):.2f} | {med('centre_m'):.2f} | "
          f"{statistics.median(r['time_s'] for r in rows):.1f} |", flush=True)


def synth(args, opts: InitialGuessOptions) -> None:
    rows_all = {}
    for preset in args.presets.split(","):
        rows = []
        for seed in (int(s) for s in args.seeds.split(",")):
            s = generate_scene(preset, seed, SynthOptions(width=1280, height=720, points=1_000_000, device=args.device))
            renderer = Renderer(s.cloud, device=args.device)
            photo = to_gray_float(s.image_bgr)
            rng = np.random.default_rng(seed)
            for k in range(args.offsets):
                pos = s.rough_position_world if k == 0 else \
                    s.pose.centre_world + np.r_[rng.uniform(-2, 2, 2), rng.uniform(-0.5, 0.5)]
                row = run_one(renderer, s.camera, photo, pos, s.pose, opts)
                print(f"  {preset} seed {seed} offset {k}: {json.dumps(row)}", flush=True)
                rows.append(row)
        rows_all[preset] = rows
    header()
    for preset, rows in rows_all.items():
        summarise(preset, rows)


def real(args, opts: InitialGuessOptions) -> None:
    by_source: dict[str, list[dict]] = {}
    for rc in real_cases(args.realdata, args.sources, args.device):
        for k in (int(v) for v in args.positions.split(",")):
            row = run_one(rc.renderer, rc.camera, rc.photo, np.array(rc.case["rough_positions"][k]), rc.truth, opts)
            print(f"  {rc.case['id']} position {k}: {json.dumps(row)}", flush=True)
            by_source.setdefault(rc.case["source"], []).append(row)
    header()
    for source, rows in by_source.items():
        summarise(source, rows)


def header() -> None:
    print("| set | runs | reported success | within 5 deg / 2 m | within 1 deg / 0.5 m | wrong poses | "
          "median rot deg | median centre m | median time s |")
    print("|---|---|---|---|---|---|---|---|---|")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["synth", "real"])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--matcher", default="auto")
    ap.add_argument("--presets", default="intersection,straight-road,campus,parking-lot,plaza,low-texture")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--offsets", type=int, default=1, help="rough positions per synthetic scene")
    ap.add_argument("--realdata", type=Path, default=REALDATA)
    ap.add_argument("--sources", default="")
    ap.add_argument("--positions", default="0,1,2")
    ap.add_argument("--pitches", default="", help="virtual camera pitches (deg), default the options'")
    ap.add_argument("--yaws", type=int, default=0, help="virtual camera yaws over 360 deg; 0: the options'")
    ap.add_argument("--work-side", type=int, default=0, help="matching size (px, longer side); 0: the options'")
    args = ap.parse_args()
    kw = {"matcher": args.matcher}
    if args.pitches:
        kw["pitches_deg"] = tuple(float(v) for v in args.pitches.split(","))
    if args.yaws:
        kw["yaws"] = args.yaws
    if args.work_side:
        kw["work_side"] = args.work_side
    (synth if args.what == "synth" else real)(args, InitialGuessOptions(**kw))


if __name__ == "__main__":
    main()
