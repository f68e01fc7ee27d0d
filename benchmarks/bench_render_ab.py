"""Render times of the views the pipeline renders, for an A/B of two checkouts run one after the other.

The CPU's speed drifts by tens of percent within minutes on the CI machine, so an A/B of render code alternates
processes of the two checkouts and compares the rounds' medians. One process prints one JSON line per case
(median of 5 renders after a warm-up, and the sum of the view's gray, which must agree between the checkouts):

    git worktree add /tmp/old <commit> && ln -s ../../kernels /tmp/old/src/roadreg/kernels
    for round in 1 2 3; do
        PYTHONPATH=/tmp/old/src python benchmarks/bench_render_ab.py --label old >> ab.jsonl
        python benchmarks/bench_render_ab.py --label new >> ab.jsonl
    done
    python benchmarks/bench_render_ab.py --summary ab.jsonl

Cases: the synthetic campus 1 (3 M points, 1280 x 1024) at full and quarter scale, 3 M frustum points (as
bench_render.py draws them) at r = 3 and adaptive, and hku-mlcc's first case at the pipeline's 1280 and 640 px,
shaded from geometry. The campus cloud is generated once and kept in --cache.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.pose import Pose
from roadreg.refine import RefineOptions
from roadreg.render import RenderOptions, Renderer

from realcases import real_cases
from reference import frustum_camera, frustum_points


def campus(cache: Path) -> tuple[PointCloud, Camera, Pose]:
    if not cache.exists():
        from roadreg.synth import SynthOptions, generate_scene

        s = generate_scene("campus", 1, SynthOptions(width=1280, height=1024, points=3_000_000))
        np.savez(cache, xyz=s.cloud.xyz_world, rgb=s.cloud.rgb, K=s.camera.K, dist=s.camera.dist,
                 T=s.pose.T_cam_from_world, size=np.array(s.camera.size))
    d = np.load(cache)
    camera = Camera(int(d["size"][0]), int(d["size"][1]), d["K"], d["dist"])
    return PointCloud.from_world(d["xyz"], rgb=d["rgb"]), camera, Pose(d["T"])


def cases(cache: Path) -> list[tuple[str, Renderer, Camera, Pose, RenderOptions]]:
    cloud, camera, pose = campus(cache)
    synthetic = Renderer(cloud, device="cpu")
    pts, vals = frustum_points(3_000_000)
    frustum = Renderer(PointCloud(np.zeros(3), pts, intensity=vals), device="cpu")
    fcam = frustum_camera(1280, 1024)
    rc = next(real_cases(sources="hku-mlcc", device="cpu"))
    shaded = RefineOptions(method="views").for_shaded_views("views")
    hcam = rc.camera.fit_image(rc.photo, shaded.work_side)[1]
    return [("campus 1280 adaptive", synthetic, camera, pose, RenderOptions()),
            ("campus 320 adaptive", synthetic, camera.scaled(0.25), pose, RenderOptions()),
            ("frustum 1280 r=3", frustum, fcam, Pose(np.eye(4)), RenderOptions(radius=3, xi=0.5, appearance="intensity")),
            ("frustum 1280 adaptive", frustum, fcam, Pose(np.eye(4)), RenderOptions(xi=0.5, appearance="intensity")),
            ("hku 1280 adaptive (headlight)", rc.renderer, hcam, rc.truth, shaded.render),
            ("hku 640 adaptive (headlight)", rc.renderer, hcam.scaled(0.5), rc.truth, shaded.render)]


def summary(path: Path) -> None:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.startswith("{")]
    labels = list(dict.fromkeys(r["label"] for r in rows))
    if len(labels) != 2:
        raise SystemExit(f"{path}: expected the rows of two labels, found {labels}")
    a, b = labels
    print(f"| view | {a} ms (range) | {b} ms (range) | {a} / {b}, median of the rounds (range) | same view |")
    print("|---|---|---|---|---|")
    for case in dict.fromkeys(r["case"] for r in rows):
        ta = [r["median_s"] * 1e3 for r in rows if r["case"] == case and r["label"] == a]
        tb = [r["median_s"] * 1e3 for r in rows if r["case"] == case and r["label"] == b]
        ratios = [x / y for x, y in zip(ta, tb)]
        same = len({r["gray_sum"] for r in rows if r["case"] == case}) == 1
        print(f"| {case} | {statistics.median(ta):.0f} ({min(ta):.0f}-{max(ta):.0f}) | {statistics.median(tb):.0f} "
              f"({min(tb):.0f}-{max(tb):.0f}) | {statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f}) | "
              f"{'yes' if same else 'no'} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", help="this checkout's name in the JSON lines")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/roadreg-ab-campus.npz"))
    ap.add_argument("--summary", type=Path, help="print the table of a file of JSON lines from two labels")
    args = ap.parse_args()
    if args.summary:
        summary(args.summary)
        return
    if not args.label:
        raise SystemExit("give --label (this checkout's name) or --summary FILE")
    for name, renderer, camera, pose, opts in cases(args.cache):
        renderer.render(camera, pose, opts)
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            view = renderer.render(camera, pose, opts)
            times.append(time.perf_counter() - t0)
        print(json.dumps({"label": args.label, "case": name, "median_s": float(np.median(times)),
                          "gray_sum": float(view.gray.sum())}), flush=True)


if __name__ == "__main__":
    main()
