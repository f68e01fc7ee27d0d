"""Write docs/synth/<preset>.png: the photo, roadreg's render at the true pose, and the cloud from above.

    python tools/synth_gallery.py [--seed 1]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from roadreg.render import Renderer
from roadreg.synth import PRESETS, SynthOptions, generate_scene

DOCS = Path(__file__).resolve().parents[1] / "docs" / "synth"


def top_view(xyz: np.ndarray, rgb: np.ndarray, half: float, size: int) -> np.ndarray:
    """(size, size, 3) BGR: the highest point per cell, north up."""
    ij = np.clip(((xyz[:, :2] + half) / (2 * half) * size).astype(int), 0, size - 1)
    order = np.argsort(xyz[:, 2])
    out = np.zeros((size, size, 3), np.uint8)
    out[size - 1 - ij[order, 1], ij[order, 0]] = rgb[order][:, ::-1]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    DOCS.mkdir(parents=True, exist_ok=True)
    opts = SynthOptions(width=1280, height=720, points=1_000_000)
    for preset in PRESETS:
        s = generate_scene(preset, args.seed, opts)
        view = Renderer(s.cloud, device="cpu").render(s.camera, s.pose)
        photo = cv2.resize(s.image_bgr, (640, 360), interpolation=cv2.INTER_AREA)
        render = cv2.resize(cv2.cvtColor(view.gray_uint8(), cv2.COLOR_GRAY2BGR), (640, 360), interpolation=cv2.INTER_AREA)
        top = top_view(s.cloud.xyz_local, s.cloud.rgb, opts.half_extent, 360)
        centre = ((s.pose.centre_world[:2] - s.origin_world[:2] + opts.half_extent) / (2 * opts.half_extent) * 360).astype(int)
        cv2.circle(top, (int(centre[0]), 359 - int(centre[1])), 5, (0, 0, 255), -1)
        panel = np.concatenate([photo, render, top], axis=1)
        for x, label in ((8, "photo (simulated camera)"), (648, "roadreg render at the true pose"), (1288, "cloud from above")):
            cv2.putText(panel, label, (x, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.imwrite(str(DOCS / f"{preset}.png"), panel, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        print(f"wrote {DOCS / f'{preset}.png'}")


if __name__ == "__main__":
    main()
