"""Render speed: roadreg's neighbor renderer against ../shared/bench/reference_render.py, same process, same data.

    python benchmarks/bench_render.py --device cuda --points 1e6,2e7,1e8 --sizes 1920x1080,3840x2160 --radii 1,2,3
    python benchmarks/bench_render.py --device cpu --points 1e6,3e6 --sizes 1280x1024 --radii 1,2,3 --reps 3
    python benchmarks/bench_render.py --device cpu --points 3e6 --sizes 1280x1024 --radii 3 --cpu-threads 1

Points are drawn in the view frustum as the reference's own benchmark draws them
(depth 5-200 m). Each figure is the median over --runs runs of the mean of --reps
back-to-back renders, after a warm-up; GPU timings synchronise before reading the clock.
Prints a Markdown table and, with --json, writes every number.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np

from roadreg.cloud import PointCloud
from roadreg.device import init_warp, resolve_device
from roadreg.pose import Pose
from roadreg.render import RenderOptions, Renderer

from reference import REFERENCE, ReferenceRender, frustum_camera, frustum_points, load_reference, timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--points", default="1e6,2e7")
    ap.add_argument("--sizes", default="1920x1080,3840x2160")
    ap.add_argument("--radii", default="1,2,3")
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--xi", type=float, default=0.5, help="foreground threshold (the reference's benchmark uses 0.5)")
    ap.add_argument("--weights", default="image", choices=["image", "paper"], help="neighbor shading weights")
    ap.add_argument("--foreground", default="plane", choices=["plane", "depth"],
                    help="neighbor foreground (depth: the paper's, as the reference renders)")
    ap.add_argument("--reference", type=Path, default=REFERENCE)
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--cpu-threads", type=int, default=None,
                    help="CPU: row bands of the per-pixel kernels on this many threads (default: every core; 1: one launch)")
    args = ap.parse_args()

    wp = init_warp()
    device = resolve_device(args.device)
    name = wp.get_device(device).name if device.startswith("cuda") else platform.processor() or platform.machine()
    ref = None if args.no_reference else load_reference(args.reference)
    rows = []
    print(f"device {device} ({name}), warp {wp.config.version}, python {sys.version.split()[0]}", flush=True)
    for n in (int(float(v)) for v in args.points.split(",")):
        pts, vals = frustum_points(n)
        cloud = PointCloud(np.zeros(3), pts, intensity=vals)
        renderer = Renderer(cloud, device=device, cpu_threads=args.cpu_threads)
        reference = ReferenceRender(ref, wp, pts, vals, device) if ref is not None else None
        for size in args.sizes.split(","):
            W, H = (int(v) for v in size.split("x"))
            camera = frustum_camera(W, H)
            pose = Pose(np.eye(4))
            if reference is not None:
                reference.use_camera(W, H, camera.fx)
            opts_z = RenderOptions(mode="direct", xi=args.xi, appearance="intensity")
            buf, _, _ = renderer.render_device(camera, pose, opts_z)

            def our_zbuf():
                params, _ = renderer._camera_arrays(camera, 0.1)
                renderer._zbuffer(buf, renderer.points, R_id, t_id, params, 2000.0)

            R_id = wp.mat33(*np.eye(3, dtype=np.float32).ravel())
            t_id = wp.vec3(0.0, 0.0, 0.0)
            reps = args.reps
            z_ours = timed(our_zbuf, wp, reps, args.runs)
            z_ref = timed(reference.zbuffer, wp, reps, args.runs) if reference is not None else float("nan")
            for r in (int(v) for v in args.radii.split(",")):
                opts = RenderOptions(radius=r, xi=args.xi, appearance="intensity", weights=args.weights,
                                     foreground=args.foreground)
                ours = timed(lambda: renderer.render_device(camera, pose, opts), wp, reps, args.runs)
                theirs = (timed(lambda: reference.render(r, args.xi), wp, reps, args.runs) if reference is not None
                          else float("nan"))
                row = {"device": device, "device_name": name, "points": n, "size": size, "radius": r,
                       "foreground": args.foreground,
                       "ours_ms": ours * 1e3, "reference_ms": theirs * 1e3, "speedup": theirs / ours,
                       "zbuffer_ms": z_ours * 1e3, "zbuffer_ref_ms": z_ref * 1e3,
                       "zbuffer_gpts_s": n / z_ours / 1e9, "mpix_s": W * H / ours / 1e6, "gpts_s": n / ours / 1e9}
                rows.append(row)
                print(json.dumps(row), flush=True)
    print()
    print("| device | points | size | r | roadreg ms | reference ms | speedup | z-buffer ms | z-buffer G pts/s | M px/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['device_name']} | {r['points']:.0e} | {r['size']} | {r['radius']} | {r['ours_ms']:.2f} | "
              f"{r['reference_ms']:.2f} | {r['speedup']:.2f}x | {r['zbuffer_ms']:.3f} | {r['zbuffer_gpts_s']:.1f} | {r['mpix_s']:.0f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
