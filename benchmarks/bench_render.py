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
import importlib.util
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.device import init_warp, resolve_device
from roadreg.pose import Pose
from roadreg.render import RenderOptions, Renderer

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "bench" / "reference_render.py"


def load_reference(path: Path):
    spec = importlib.util.spec_from_file_location("reference_render", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def frustum_points(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    z = rng.uniform(5, 200, n).astype(np.float32)
    x = (rng.uniform(-1, 1, n) * z * 0.9).astype(np.float32)
    y = (rng.uniform(-0.2, 1, n) * z * 0.5).astype(np.float32)
    return np.stack([x, y, z], 1), rng.uniform(0, 1, n).astype(np.float32)


def timed(fn, wp, reps: int, runs: int) -> float:
    """Median over runs of the mean seconds per call."""
    fn()
    wp.synchronize()
    samples = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        wp.synchronize()
        samples.append((time.perf_counter() - t0) / reps)
    return statistics.median(samples)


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
        ref_pts = ref_vals = None
        if ref is not None:
            ref_pts = wp.array(pts, dtype=wp.vec3, device=device)
            ref_vals = wp.array(vals, dtype=float, device=device)
        for size in args.sizes.split(","):
            W, H = (int(v) for v in size.split("x"))
            f = W * 0.8
            camera = Camera(W, H, [[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1]])
            pose = Pose(np.eye(4))
            if ref is not None:
                zb = wp.empty((H, W), dtype=wp.uint64, device=device)
                out = wp.empty((H, W), dtype=float, device=device)
                pm = wp.empty((H, W), dtype=wp.vec3, device=device)
                R = wp.mat33(*np.eye(3, dtype=np.float32).ravel())
                t = wp.vec3(0.0, 0.0, 0.0)

                def ref_zbuf():
                    zb.fill_(wp.uint64(0xFFFFFFFFFFFFFFFF))
                    wp.launch(ref.project_zbuf, dim=n, inputs=[ref_pts, R, t, f, f, W / 2, H / 2, W, H, zb], device=device)

            opts_z = RenderOptions(mode="direct", xi=args.xi, appearance="intensity")
            buf, _, _ = renderer.render_device(camera, pose, opts_z)

            def our_zbuf():
                from roadreg.kernels.zbuffer import zbuffer_points

                params, _ = renderer._camera_arrays(camera, 0.1)
                buf.keys.fill_(wp.uint64(0xFFFFFFFFFFFFFFFF))
                wp.launch(kernel=zbuffer_points, dim=n, inputs=[renderer.points, R_id, t_id, params, 2000.0],
                          outputs=[buf.keys], device=device)

            R_id = wp.mat33(*np.eye(3, dtype=np.float32).ravel())
            t_id = wp.vec3(0.0, 0.0, 0.0)
            reps = args.reps
            z_ours = timed(our_zbuf, wp, reps, args.runs)
            z_ref = timed(ref_zbuf, wp, reps, args.runs) if ref is not None else float("nan")
            for r in (int(v) for v in args.radii.split(",")):
                opts = RenderOptions(radius=r, xi=args.xi, appearance="intensity", weights=args.weights,
                                     foreground=args.foreground)
                ours = timed(lambda: renderer.render_device(camera, pose, opts), wp, reps, args.runs)
                if ref is not None:
                    def ref_full():
                        ref_zbuf()
                        wp.launch(ref.neighbor_render, dim=(H, W),
                                  inputs=[zb, ref_pts, ref_vals, R, t, f, f, W / 2, H / 2, W, H, r, args.xi, out, pm],
                                  device=device)
                    theirs = timed(ref_full, wp, reps, args.runs)
                else:
                    theirs = float("nan")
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
