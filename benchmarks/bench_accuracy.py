"""Whole-registration accuracy (initial guess + refinement) on synthetic scenes and on the real cases.

    python benchmarks/bench_accuracy.py synth --presets intersection,straight-road --seeds 1,2,3 --positions 3
    python benchmarks/bench_accuracy.py synth --size 1280x1024 --points 3000000 --device cuda
    python benchmarks/bench_accuracy.py real --sources hku-mlcc --positions 0,1,2 [--pitches 0,12]
    python benchmarks/bench_accuracy.py real --sources hku-mlcc --positions 0,1,2 --no-views-features
    python benchmarks/bench_accuracy.py real --sources hku-mlcc --positions 0,1,2 --views-pnp-runs 1
    python benchmarks/bench_accuracy.py real --sources hku-mlcc --positions 0,1,2 --views-settle 0.5,0.2
    python benchmarks/bench_accuracy.py synth --positions 3 --refine-method edges  # line features instead

Synthetic: per run the rotation and centre errors, the stage whose pose was kept, and
the cones' ground-distance errors (max / median / RMSE %); rough positions: the scene's
own, then uniform +-2 m horizontally, +-0.5 m vertically. Real: rotation and centre
errors against the case's ground truth. A success outside 5 deg / 2 m counts as wrong; within
1 deg / 0.5 m is the real-data protocol's success (../shared/realdata/README.md). Times come with the
machine yardstick (benchmarks/reference.py) read before and after the runs, and in units of it.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from roadreg.device import resolve_device
from roadreg.evaluate import cone_distance_errors, pose_errors
from roadreg.initial import InitialGuessOptions
from roadreg.io.images import to_gray_float
from roadreg.pipeline import RegisterOptions, register
from roadreg.pose import Pose
from roadreg.refine import REFINE_METHODS, RefineOptions
from roadreg.render import Renderer
from roadreg.synth import SynthOptions, generate_scene

from realcases import REALDATA, real_cases
from reference import REFERENCE, Yardstick



def run_one(renderer, camera, photo, position, truth: Pose, opts: RegisterOptions) -> dict:
    t0 = time.perf_counter()
    reg = register(renderer, camera, photo, position, opts)
    row = {"success": reg.success, "reason": reg.reason, "stage": reg.stage, "time_s": time.perf_counter() - t0,
           "initial_s": reg.timings_s.get("initial_guess"), "refine_s": reg.timings_s.get("refine"),
           "refine_rounds": reg.refinement.rounds if reg.refinement is not None else 0,
           "margin": reg.similarity_margin, "ground_gap": reg.ground_gap,
           "ground_scan_s": reg.timings_s.get("ground_scan")}
    refused = {"refine": reg.refinement, "initial": reg.initial}.get(reg.stage) if not reg.success else None
    if refused is not None and refused.pose is not None:  # a pose the margin or the ground scan turned down
        row.update(refused_rot_deg=refused.pose.rotation_error_deg(truth),
                   refused_centre_m=refused.pose.centre_error_m(truth))
    if reg.pose is not None:
        e = pose_errors(reg.pose, truth)
        row.update(rot_deg=e["rotation_deg"], centre_m=e["centre_m"])
        if reg.initial is not None and reg.initial.pose is not None:
            row.update(initial_rot_deg=reg.initial.pose.rotation_error_deg(truth),
                       initial_centre_m=reg.initial.pose.centre_error_m(truth))
        r = reg.refinement
        if r is not None and r.pose is not None and reg.stage != "refine":  # refined, but not kept: how far off?
            row.update(unkept_refined_rot_deg=r.pose.rotation_error_deg(truth),
                       unkept_refined_centre_m=r.pose.centre_error_m(truth))
        row["_pose"] = reg.pose
    return row


def with_cones(renderer, scene, row: dict) -> dict:
    """row (from run_one) with the synthetic scene's cone-pair ground-distance errors at the registered pose."""
    pose = row.pop("_pose", None)
    if pose is not None and len(scene.cones_world) >= 2:
        c = cone_distance_errors(renderer, scene.camera, pose, scene.cones_world, scene.cones_px)
        row.update(cones_max_pct=c["max_pct"], cones_median_pct=c["median_pct"], cones_rmse_pct=c["rmse_pct"])
    return row


def summarise(label: str, rows: list[dict], yardstick: float) -> None:
    ok = [r for r in rows if r["success"]]
    right = [r for r in ok if r["rot_deg"] < 5 and r["centre_m"] < 2]
    close = sum(r["rot_deg"] < 1 and r["centre_m"] < 0.5 for r in ok)  # the real-data protocol's success
    med = lambda k, rs: statistics.median(r[k] for r in rs) if rs else float("nan")  # noqa: E731
    mean = lambda k, rs: statistics.fmean(r[k] for r in rs) if rs else float("nan")  # noqa: E731
    cones = [r["cones_rmse_pct"] for r in right if r.get("cones_rmse_pct") is not None]
    print(f"| {label} | {len(rows)} | {len(ok)} | {len(ok) - len(right)} | {close} | {mean('rot_deg', right):.3f} | "
          f"{med('rot_deg', right):.3f} | {mean('centre_m', right):.3f} | {med('centre_m', right):.3f} | "
          f"{statistics.fmean(cones) if cones else float('nan'):.2f} | {med('time_s', rows):.1f} | "
          f"{med('time_s', rows) / yardstick:.1f} |", flush=True)


def header() -> None:
    print("| set | runs | success | wrong | within 1 deg / 0.5 m | mean rot deg | median rot deg | mean centre m | "
          "median centre m | mean cone RMSE % | median time s | median time in yardsticks |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")


def print_table(groups: dict[str, list[dict]], yardstick_s: float) -> None:
    """The header, then a line of `summarise` per group of run rows (label -> rows)."""
    header()
    for label, rows in groups.items():
        summarise(label, rows, yardstick_s)


def synth(args, opts: RegisterOptions) -> dict[str, list[dict]]:
    out = {}
    for preset in args.presets.split(","):
        rows = []
        for seed in (int(s) for s in args.seeds.split(",")):
            width, height = (int(v) for v in args.size.split("x"))
            s = generate_scene(preset, seed, SynthOptions(width=width, height=height, points=args.points,
                                                          device=resolve_device(args.device)))
            renderer = Renderer(s.cloud, device=args.device)
            photo = to_gray_float(s.image_bgr)
            rng = np.random.default_rng(seed)
            for k in range(int(args.positions)):
                pos = s.rough_position_world if k == 0 else \
                    s.pose.centre_world + np.r_[rng.uniform(-2, 2, 2), rng.uniform(-0.5, 0.5)]
                row = with_cones(renderer, s, run_one(renderer, s.camera, photo, pos, s.pose, opts))
                print(f"  {preset} seed {seed} position {k}: {json.dumps(row)}", flush=True)
                rows.append(row)
        out[preset] = rows
    return out


def real(args, opts: RegisterOptions) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for rc in real_cases(args.realdata, args.sources, args.device):
        for k in (int(v) for v in args.positions.split(",")):
            row = run_one(rc.renderer, rc.camera, rc.photo, np.array(rc.case["rough_positions"][k]), rc.truth, opts)
            row.pop("_pose", None)
            print(f"  {rc.case['id']} position {k}: {json.dumps(row)}", flush=True)
            out.setdefault(rc.case["source"], []).append(row)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["synth", "real"])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--matcher", default="auto")
    ap.add_argument("--presets", default="intersection,straight-road,campus,parking-lot,plaza,low-texture")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--positions", default="1", help="synth: rough positions per scene; real: indices, e.g. 0,1,2")
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--size", default="1280x720", help="synth: photo size WxH")
    ap.add_argument("--realdata", type=Path, default=REALDATA)
    ap.add_argument("--sources", default="")
    ap.add_argument("--pitches", default="", help="virtual camera pitches (deg), default the options'")
    ap.add_argument("--refine-method", default=RefineOptions.method, choices=REFINE_METHODS,
                    help="refinement of clouds with colour or intensity (geometry-only clouds: pooled views, then "
                         "the feature-metric alignment)")
    ap.add_argument("--no-views-features", action="store_true",
                    help="pooled views without their feature-metric alignment (the stop 18 refinement)")
    ap.add_argument("--views-pnp-runs", type=int, default=RefineOptions.views_pnp_runs,
                    help="robust PnP runs averaged on the pooled views' matches (1: stop 19's single run)")
    ap.add_argument("--views-settle", default=f"{RefineOptions.views_settle_deg},{RefineOptions.views_settle_m}",
                    help="DEG,M: a pooled round that moves the pose further starts another (stop 30)")
    ap.add_argument("--initial-threads", type=int, default=None,
                    help="views the initial guess renders and matches at once (default: the cores, 8 at most)")
    ap.add_argument("--reference", type=Path, default=REFERENCE, help="the reference renderer (machine yardstick)")
    args = ap.parse_args(argv)
    settle_deg, settle_m = (float(v) for v in args.views_settle.split(","))
    kw = {"pitches_deg": tuple(float(p) for p in args.pitches.split(","))} if args.pitches else {}
    opts = RegisterOptions(initial=InitialGuessOptions(matcher=args.matcher, threads=args.initial_threads, **kw),
                           refine=RefineOptions(method=args.refine_method, views_features=not args.no_views_features,
                                                 views_pnp_runs=args.views_pnp_runs, views_settle_deg=settle_deg,
                                                 views_settle_m=settle_m))
    yardstick = Yardstick(resolve_device(args.device), args.reference)
    groups = synth(args, opts) if args.what == "synth" else real(args, opts)
    yardstick.read_again()
    print_table(groups, yardstick.mean_s)
    print(yardstick.line())


if __name__ == "__main__":
    main()
