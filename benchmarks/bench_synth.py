"""Time synthetic scene generation (plan, survey cloud, photo, files) per preset.

    python benchmarks/bench_synth.py --size 1280x720 --points 1e6 --repeat 3 [--device cpu]
"""
from __future__ import annotations

import argparse
import platform
import statistics
import tempfile
import time

from roadreg.synth import PRESETS, SynthOptions, generate_scene, write_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--points", type=float, default=1e6)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    opts = SynthOptions(width=w, height=h, points=int(args.points), device=args.device)
    generate_scene("low-texture", 0, SynthOptions(width=64, height=36, points=1000, device=args.device))  # compile kernels
    print(f"# {platform.processor() or platform.machine()}, {args.size}, {int(args.points)} points, device {args.device}")
    print("| preset | generate (s, median) | write files (s, median) |")
    print("| --- | --- | --- |")
    for preset in args.presets.split(","):
        gen, write = [], []
        for k in range(args.repeat):
            t0 = time.perf_counter()
            scene = generate_scene(preset, k, opts)
            t1 = time.perf_counter()
            with tempfile.TemporaryDirectory() as tmp:
                write_scene(scene, tmp)
            t2 = time.perf_counter()
            gen.append(t1 - t0)
            write.append(t2 - t1)
        print(f"| {preset} | {statistics.median(gen):.2f} | {statistics.median(write):.2f} |")


if __name__ == "__main__":
    main()
