"""Ablations of the whole registration on synthetic scenes (the seed paper's Table III and more), and the
error against the rough position's offset.

    python benchmarks/bench_ablation.py variants --json /tmp/ablation.json
    python benchmarks/bench_ablation.py offsets --json /tmp/offsets.json
    python benchmarks/plot_accuracy.py /tmp/ablation.json /tmp/offsets.json --out benchmarks/accuracy.png

variants: each textured preset, seed 1, from the scene's rough position, with a 3 M-point survey (5-6 cm
spacing on open ground), registered with one thing changed at a time: the paper's depth foreground, direct
projection, the photometric samples at the view's pixels instead of the cloud's points, intensity instead
of RGB, the cloud thinned to 3 / 8 / 15 cm voxels, the SIFT and ALIKED +
LightGlue matchers, line-feature refinement with Canny, LSD or HED edges. offsets: intersection 1 from rough
positions 0-8 m (horizontal, random direction) off the true centre. real: the seed paper's Table III on real
cases (by default hku-mlcc's dense map, from rough position 0): the paper's foreground, direct projection, the
cloud thinned to 8 / 15 cm voxels, the SIFT and ALIKED + LightGlue matchers, views pitched 0 and 12 deg as in
bench_accuracy.py's real runs.

    python benchmarks/bench_ablation.py real --sources hku-mlcc --positions 0 --json /tmp/ablation_real.json

Every table gives the median time in units of the machine yardstick (benchmarks/reference.py) too.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from roadreg.cloud import PointCloud
from roadreg.device import resolve_device
from roadreg.initial import InitialGuessOptions
from roadreg.io.images import to_gray_float
from roadreg.pipeline import RegisterOptions
from roadreg.refine import RefineOptions
from roadreg.render import RenderOptions, Renderer
from roadreg.synth import SynthOptions, generate_scene

from bench_accuracy import print_table, run_one, with_cones
from realcases import REALDATA, real_cases
from reference import REFERENCE, Yardstick

PRESETS = ("intersection", "straight-road", "campus", "parking-lot", "plaza")


def with_render(render: RenderOptions) -> RegisterOptions:
    return RegisterOptions(initial=InitialGuessOptions(render=render), refine=RefineOptions(render=render))


def with_pitches(opts: RegisterOptions, pitches_deg: tuple[float, ...]) -> RegisterOptions:
    return dataclasses.replace(opts, initial=dataclasses.replace(opts.initial, pitches_deg=pitches_deg))


# name -> (cloud transform, registration options)
VARIANTS = {
    "default": (None, RegisterOptions()),
    "paper foreground (depth within xi)": (None, with_render(RenderOptions(foreground="depth"))),
    "direct projection": (None, with_render(RenderOptions(mode="direct"))),
    "photometric samples at pixels": (None, RegisterOptions(refine=RefineOptions(photometric_at="pixels"))),
    "intensity instead of RGB": (lambda c: dataclasses.replace(c, rgb=None), RegisterOptions()),
    "3 cm voxels": (lambda c: c.voxel_downsample(0.03), RegisterOptions()),
    "8 cm voxels": (lambda c: c.voxel_downsample(0.08), RegisterOptions()),
    "15 cm voxels": (lambda c: c.voxel_downsample(0.15), RegisterOptions()),
    "sift": (None, RegisterOptions(initial=InitialGuessOptions(matcher="sift"))),
    "aliked-lightglue": (None, RegisterOptions(initial=InitialGuessOptions(matcher="aliked-lightglue"))),
    "edges refinement (canny)": (None, RegisterOptions(refine=RefineOptions(method="edges", edges="canny"))),
    "edges refinement (lsd)": (None, RegisterOptions(refine=RefineOptions(method="edges", edges="lsd"))),
    "edges refinement (hed)": (None, RegisterOptions(refine=RefineOptions(method="edges", edges="hed"))),
}
# those that apply to a cloud without colour (its shaded views are refined by pooled views, whatever the method)
REAL_VARIANTS = ("default", "paper foreground (depth within xi)", "direct projection", "8 cm voxels", "15 cm voxels",
                 "sift", "aliked-lightglue")


def density_per_m2(cloud: PointCloud, centre_world: np.ndarray) -> float:
    """Points per m^2 of ground within 30 m of the camera (horizontally)."""
    d = np.linalg.norm(cloud.xyz_world[:, :2] - centre_world[:2], axis=1)
    return float(np.count_nonzero(d < 30.0) / (np.pi * 30.0**2))


def scene_options(args) -> SynthOptions:
    """The synthetic scenes' options: --size WxH, --points, --device."""
    width, height = (int(v) for v in args.size.split("x"))
    return SynthOptions(width=width, height=height, points=args.points, device=resolve_device(args.device))


def variants(args) -> tuple[list[dict], dict[str, list[dict]]]:
    """Every run's row, and the rows by table line."""
    names = args.only.split(",") if args.only else list(VARIANTS)
    rows = []
    for preset in args.presets.split(","):
        s = generate_scene(preset, 1, scene_options(args))
        photo = to_gray_float(s.image_bgr)
        for name in names:
            transform, opts = VARIANTS[name]
            cloud = transform(s.cloud) if transform else s.cloud
            renderer = Renderer(cloud, device=args.device)
            row = with_cones(renderer, s, run_one(renderer, s.camera, photo, s.rough_position_world, s.pose, opts))
            row.update(variant=name, preset=preset, points=len(cloud), density_m2=density_per_m2(cloud, s.pose.centre_world))
            print(f"  {preset} / {name}: {json.dumps(row)}", flush=True)
            rows.append(row)
    return rows, {name: [r for r in rows if r["variant"] == name] for name in names}


def real(args) -> tuple[list[dict], dict[str, list[dict]]]:
    """The real cases with each variant: every run's row, and the rows by table line."""
    names = args.only.split(",") if args.only else list(REAL_VARIANTS)
    pitches = tuple(float(p) for p in args.pitches.split(","))
    rows, cache, cloud_of = [], {}, None
    for rc in real_cases(args.realdata, args.sources, args.device):
        if rc.renderer is not cloud_of:  # a new cloud: its variants' renderers replace the last one's
            cache, cloud_of = {}, rc.renderer
        for name in names:
            transform, opts = VARIANTS[name]
            if transform is not None and name not in cache:
                cache[name] = Renderer(transform(rc.renderer.cloud), device=args.device)
            renderer = cache.get(name, rc.renderer)
            for k in (int(v) for v in args.positions.split(",")):
                row = run_one(renderer, rc.camera, rc.photo, np.array(rc.case["rough_positions"][k]), rc.truth,
                              with_pitches(opts, pitches))
                row.pop("_pose", None)
                row.update(variant=name, case=rc.case["id"], position=k, points=len(renderer.cloud))
                print(f"  {rc.case['id']} position {k} / {name}: {json.dumps(row)}", flush=True)
                rows.append(row)
    return rows, {name: [r for r in rows if r["variant"] == name] for name in names}


def offsets(args) -> tuple[list[dict], dict[str, list[dict]]]:
    """Intersection 1 from each offset: every run's row, and the rows by table line."""
    s = generate_scene("intersection", 1, scene_options(args))
    renderer = Renderer(s.cloud, device=args.device)
    photo = to_gray_float(s.image_bgr)
    rng = np.random.default_rng(0)
    rows = []
    for offset in (float(v) for v in args.offsets.split(",")):
        for _ in range(args.repeats):
            a = rng.uniform(0, 2 * np.pi)
            pos = s.pose.centre_world + offset * np.array([np.cos(a), np.sin(a), 0.0])
            row = with_cones(renderer, s, run_one(renderer, s.camera, photo, pos, s.pose, RegisterOptions()))
            row.update(offset_m=offset)
            print(f"  offset {offset:.1f} m: {json.dumps(row)}", flush=True)
            rows.append(row)
    return rows, {f"{offset:.1f} m": [r for r in rows if r["offset_m"] == offset]
                  for offset in sorted({r["offset_m"] for r in rows})}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["variants", "offsets", "real"])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--only", default="", help="comma-separated variant names (default: all)")
    ap.add_argument("--points", type=int, default=3_000_000)
    ap.add_argument("--size", default="1280x720", help="variants, offsets: photo size WxH")
    ap.add_argument("--offsets", default="0,1,2,3,4,6,8", help="offsets: horizontal distances (m)")
    ap.add_argument("--repeats", type=int, default=2, help="offsets: random directions per distance")
    ap.add_argument("--sources", default="hku-mlcc", help="real: comma-separated sources")
    ap.add_argument("--positions", default="0", help="real: rough position indices, e.g. 0,1,2")
    ap.add_argument("--pitches", default="0,12", help="real: virtual camera pitches (deg)")
    ap.add_argument("--realdata", type=Path, default=REALDATA)
    ap.add_argument("--reference", type=Path, default=REFERENCE, help="the reference renderer (machine yardstick)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    yardstick = Yardstick(resolve_device(args.device), args.reference)
    rows, table = {"variants": variants, "offsets": offsets, "real": real}[args.what](args)
    yardstick.read_again()
    print_table(table, yardstick.mean_s)
    print(yardstick.line())
    if args.json:
        args.json.write_text(json.dumps({"what": args.what, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
