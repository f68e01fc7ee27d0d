"""Per-kernel time of one neighbor render (which stage costs what), and the neighbor kernel at several block sizes.

    python benchmarks/profile_render.py --device cuda --points 2e7 --size 3840x2160 --radii 1,3
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from reference import frustum_camera, frustum_points
from roadreg.cloud import PointCloud
from roadreg.device import init_warp, resolve_device
from roadreg.pose import Pose
from roadreg.render import RenderOptions, Renderer


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="auto")
    ap.add_argument("--points", default="2e7")
    ap.add_argument("--size", default="3840x2160")
    ap.add_argument("--radii", default="1,3")
    ap.add_argument("--reps", type=int, default=20)
    args = ap.parse_args()
    wp = init_warp()
    device = resolve_device(args.device)
    n = int(float(args.points))
    W, H = (int(v) for v in args.size.split("x"))
    pts, vals = frustum_points(n)
    renderer = Renderer(PointCloud(np.zeros(3), pts, intensity=vals), device=device)
    camera = frustum_camera(W, H)
    pose = Pose(np.eye(4))
    real_launch = wp.launch
    real_tiled = wp.launch_tiled
    for r in (int(v) for v in args.radii.split(",")):
        opts = RenderOptions(radius=r, xi=0.5, appearance="intensity")
        renderer.render_device(camera, pose, opts)
        recorded = []

        def record(*a, **k):
            recorded.append((real_launch, a, k))
            real_launch(*a, **k)

        def record_tiled(*a, **k):
            recorded.append((real_tiled, a, k))
            real_tiled(*a, **k)

        wp.launch, wp.launch_tiled = record, record_tiled
        renderer.render_device(camera, pose, opts)
        wp.launch, wp.launch_tiled = real_launch, real_tiled
        wp.synchronize()
        print(f"N={n} {W}x{H} r={r}")
        for launch, a, k in recorded:
            def once():
                launch(*a, **k)
            once()
            wp.synchronize()
            samples = []
            for _ in range(5):
                t0 = time.perf_counter()
                for _ in range(args.reps):
                    once()
                wp.synchronize()
                samples.append((time.perf_counter() - t0) / args.reps)
            print(f"  {k['kernel'].key:20s} {statistics.median(samples) * 1e3:8.3f} ms")
        launch, a, k = next(rec for rec in recorded if rec[2]["kernel"].key.startswith("neighbor_render"))
        if launch is real_tiled:
            continue  # its block size is fixed by the tile shape
        for block in (64, 128, 256, 512):
            kb = dict(k, block_dim=block)
            real_launch(*a, **kb)
            wp.synchronize()
            t0 = time.perf_counter()
            for _ in range(args.reps):
                real_launch(*a, **kb)
            wp.synchronize()
            print(f"  neighbor_render block_dim={block:4d} {(time.perf_counter() - t0) / args.reps * 1e3:8.3f} ms")


if __name__ == "__main__":
    main()
