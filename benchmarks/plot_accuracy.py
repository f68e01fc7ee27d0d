"""Plot of the whole registration's error against the rough position's offset and against point density.

    pip install ".[bench]"
    python benchmarks/plot_accuracy.py /tmp/ablation.json /tmp/offsets.json --out benchmarks/accuracy.png

Reads the --json outputs of bench_ablation.py (variants: the voxel-thinned clouds give the density axis;
offsets: the offset axis). Failed runs are drawn at the top edge of each panel.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

DENSITY_VARIANTS = ("default", "3 cm voxels", "8 cm voxels", "15 cm voxels")
FAILED_DEG = 1.0  # where failures are drawn (deg)


def _errors(rows: list[dict], x_key: str) -> tuple[list, list, list]:
    ok = [r for r in rows if r["success"]]
    failed = [r[x_key] for r in rows if not r["success"]]
    return [r[x_key] for r in ok], [r["rot_deg"] for r in ok], failed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("inputs", type=Path, nargs="+", help="bench_ablation.py --json files")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/accuracy.png"))
    args = ap.parse_args()
    runs = {d["what"]: d["rows"] for d in (json.loads(p.read_text()) for p in args.inputs)}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    if "offsets" in runs:
        x, y, failed = _errors(runs["offsets"], "offset_m")
        axes[0].scatter(x, y, label="registered")
        axes[0].scatter(failed, [FAILED_DEG] * len(failed), marker="x", color="red", label="failed")
        axes[0].set_xlabel("rough position offset (m, horizontal)")
    if "variants" in runs:
        rows = [r for r in runs["variants"] if r["variant"] in DENSITY_VARIANTS]
        x, y, failed = _errors(rows, "density_m2")
        axes[1].scatter(x, y, label="registered")
        axes[1].scatter(failed, [FAILED_DEG] * len(failed), marker="x", color="red", label="failed")
        axes[1].set_xscale("log")
        axes[1].set_xlabel("ground points per m$^2$ within 30 m (voxel-thinned clouds)")
    for ax, title in zip(axes, ("error vs rough position (intersection 1)", "error vs point density (5 presets)")):
        ax.set_yscale("log")
        ax.set_ylabel("rotation error (deg)")
        ax.set_title(title)
        ax.axhline(0.05, color="gray", linestyle="--", linewidth=0.8)
        ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
