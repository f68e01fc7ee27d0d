"""3D edge samples from a rendered view: appearance edges plus geometric ones (depth steps on the
foreground side, creases of the normal map), lifted through the view's per-pixel xyz."""
from __future__ import annotations

import numpy as np

from roadreg.edges.detect import edges_and_gradient
from roadreg.render import RenderResult
from roadreg.render.fill import fill_holes


def depth_edges(depth: np.ndarray, valid: np.ndarray, rel_step: float = 0.05, min_step_m: float = 0.3) -> np.ndarray:
    """(H, W) bool: pixels in front of a neighbour by more than max(min_step, rel_step * depth)."""
    d = np.where(valid, depth, np.inf).astype(np.float32)
    out = np.zeros(d.shape, bool)
    for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        nb = np.roll(d, (dy, dx), axis=(0, 1))
        step = np.maximum(min_step_m, rel_step * d)
        with np.errstate(invalid="ignore"):  # inf - inf where both are empty
            out |= valid & (nb - d > step) & np.isfinite(d)
    out[[0, -1], :] = False
    out[:, [0, -1]] = False
    return out


def crease_edges(normal: np.ndarray, valid: np.ndarray, angle_deg: float = 30.0) -> np.ndarray:
    """(H, W) bool: pixels whose normal turns by more than angle_deg to the next pixel (box corners, kerbs)."""
    n = np.where(valid[..., None], normal, 0.0).astype(np.float32)
    cos_max = np.cos(np.radians(angle_deg))
    out = np.zeros(valid.shape, bool)
    for dy, dx in ((0, 1), (1, 0)):
        nb = np.roll(n, (-dy, -dx), axis=(0, 1))
        nb_valid = np.roll(valid, (-dy, -dx), axis=(0, 1))
        out |= valid & nb_valid & (np.einsum("hwk,hwk->hw", n, nb) < cos_max)
    out[[0, -1], :] = False
    out[:, [0, -1]] = False
    return out


def view_edges(view: RenderResult, method: str = "canny", geometric: bool = True, model: str | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Edge pixels (H, W) bool of a rendered view, of its appearance and, with geometric=True, of its geometry;
    and the gradient (H, W, 2) of its appearance (edges_and_gradient, `model` for its onnx method)."""
    mask, gradient = edges_and_gradient(fill_holes(view.gray, view.valid), method, valid=view.valid, model=model)
    mask &= view.valid
    if geometric:
        mask |= depth_edges(view.depth, view.valid) | crease_edges(view.normal_cam, view.valid)
    return mask, gradient


def sample_edges(view: RenderResult, mask: np.ndarray, max_samples: int, cell_px: int = 3,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Evenly spread edge samples: at most one per cell_px x cell_px cell, then at most max_samples.

    Returns xyz_world (N, 3) float64 and their pixels uv_px (N, 2) in the view.
    """
    rows, cols = np.nonzero(mask & view.valid)
    if rows.size == 0:
        return np.zeros((0, 3)), np.zeros((0, 2))
    cell = (rows // cell_px) * (view.valid.shape[1] // cell_px + 1) + cols // cell_px
    _, first = np.unique(cell, return_index=True)
    rows, cols = rows[first], cols[first]
    if rows.size > max_samples:
        keep = np.sort(np.random.default_rng(seed).choice(rows.size, max_samples, replace=False))
        rows, cols = rows[keep], cols[keep]
    return view.xyz_world[rows, cols].astype(np.float64), np.stack([cols, rows], 1).astype(np.float64)
