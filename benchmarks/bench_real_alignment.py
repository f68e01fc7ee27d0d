"""How well views rendered at the ground-truth pose line up with the real photos, against 1 deg off.

For every case in ../shared/realdata: gradient correlation (roadreg.similarity) of the
render at the true pose and at four poses rotated by 1 deg (camera pitch and yaw, both
signs). Dense maps are rendered at half resolution, sweeps at a quarter.

    python benchmarks/bench_real_alignment.py --device cpu
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.io import read_cloud, read_image
from roadreg.io.images import to_gray_float
from roadreg.pose import Pose, so3_exp
from roadreg.render import RenderOptions, Renderer
from roadreg.similarity import gradient_correlation

REALDATA = Path(__file__).resolve().parents[2] / "shared" / "realdata"


def rotated(pose: Pose, axis: int, deg: float) -> Pose:
    v = np.zeros(3)
    v[axis] = np.radians(deg)
    T = np.eye(4)
    T[:3, :3] = so3_exp(v)
    return Pose(T @ pose.T_cam_from_world)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="auto")
    ap.add_argument("--realdata", type=Path, default=REALDATA)
    args = ap.parse_args()
    cases = json.loads((args.realdata / "cases.json").read_text())["cases"]
    renderers: dict[str, Renderer] = {}
    print("| case | scale | true pose | best of 1 deg off | ratio | render s |")
    print("|---|---|---|---|---|---|")
    for case in cases:
        if case["cloud"] not in renderers:
            renderers[case["cloud"]] = Renderer(read_cloud(args.realdata / case["cloud"]), device=args.device)
        renderer = renderers[case["cloud"]]
        camera = Camera(case["width"], case["height"], np.array(case["K"]), np.array(case["dist"]))
        pose = Pose(np.array(case["T_cam_from_world"]))
        photo = to_gray_float(read_image(args.realdata / case["image"]))
        opts = RenderOptions(scale=0.5 if case["kind"] == "dense-map" else 0.25)
        scores = []
        t0 = time.perf_counter()
        for p in [pose] + [rotated(pose, axis, s) for axis in (0, 1) for s in (1.0, -1.0)]:
            view = renderer.render(camera, p, opts)
            small = cv2.resize(photo, view.camera.size, interpolation=cv2.INTER_AREA)
            scores.append(gradient_correlation(view.gray, small, view.valid))
        dt = (time.perf_counter() - t0) / 5
        print(f"| {case['id']} | {opts.scale} | {scores[0]:.4f} | {max(scores[1:]):.4f} | {scores[0] / max(scores[1:]):.3f} | {dt:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
