"""Edge probability maps from an ONNX edge network: HED (shipped in data/models, made by
tools/export_hed_onnx.py) or any model of the same interface given by path (e.g. a Segment-Anything
boundary model exported to it):

    image (1, 3, H, W) float32 RGB in [0, 255], H and W multiples of 16
      ->  edge (1, 1, H, W) float32 edge probability in [0, 1]
"""
from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from roadreg.models import load_session

HED_MODEL = Path(str(resources.files("roadreg.data") / "models" / "hed.onnx"))


class EdgeNetwork:
    """An ONNX edge network run on images resized to at most `max_side` px (multiples of 16)."""

    def __init__(self, path: str | Path = HED_MODEL, max_side: int = 640):
        self.path = Path(path)
        self.max_side = max_side
        self._session = load_session(self.path, inputs={"image": 4}, outputs=("edge",))

    def probability(self, gray: np.ndarray) -> np.ndarray:
        """(H, W) float32 edge probability of a (H, W) float gray image in [0, 1], at the image's own size."""
        h, w = gray.shape
        scale = min(1.0, self.max_side / max(h, w))
        size = (max(16, int(round(w * scale / 16)) * 16), max(16, int(round(h * scale / 16)) * 16))
        small = cv2.resize(np.asarray(gray, np.float32), size, interpolation=cv2.INTER_AREA)
        x = np.repeat(np.clip(small, 0.0, 1.0)[None, None] * 255.0, 3, axis=1).astype(np.float32)
        prob = self._session.run(None, {"image": x})[0][0, 0]
        return cv2.resize(prob, (w, h), interpolation=cv2.INTER_LINEAR)


@functools.lru_cache(maxsize=4)
def edge_network(path: str | None = None) -> EdgeNetwork:
    """The network of `path` (None: the shipped HED), loaded once per process."""
    return EdgeNetwork(HED_MODEL if path is None else path)


def ridge_maxima(prob: np.ndarray, gradient: np.ndarray, keep: float, valid: np.ndarray | None = None,
                 floor: float = 0.2) -> np.ndarray:
    """(H, W) bool one-pixel edges: where the probability is at least its (1 - keep) quantile (and `floor`) and
    no lower than its two neighbours across the edge, along the image's gradient (H, W, 2)."""
    sel = prob[valid] if valid is not None else prob
    if sel.size == 0:
        return np.zeros(prob.shape, bool)
    threshold = max(float(np.quantile(sel, max(0.0, 1.0 - keep))), floor)
    # the gradient's direction, to the nearest of 0, 45, 90, 135 deg: the pixel steps across the edge
    angle = np.mod(np.degrees(np.arctan2(gradient[..., 1], gradient[..., 0])), 180.0)
    sector = np.round(angle / 45.0).astype(np.int64) % 4
    padded = np.pad(prob, 1, mode="edge")
    h, w = prob.shape
    out = prob >= threshold
    for k, (du, dv) in enumerate(((1, 0), (1, 1), (0, 1), (-1, 1))):
        ahead = padded[1 + dv:1 + dv + h, 1 + du:1 + du + w]
        behind = padded[1 - dv:1 - dv + h, 1 - du:1 - du + w]
        out &= (sector != k) | ((prob >= ahead) & (prob >= behind))
    return out
