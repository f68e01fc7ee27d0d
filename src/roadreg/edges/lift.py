"""3D edge samples from a rendered view: appearance edges plus geometric ones (depth steps on the
foreground side, creases of the normal map), lifted through the view's per-pixel xyz."""
from __future__ import annotations

import numpy as np

from roadreg.edges.detect import edges_and_gradient
from roadreg.render import RenderResult
from roadreg.render.fill import fill_holes


_NEIGHBOURS = ((0, 1), (1, 0), (0, -1), (-1, 0))  # (dy, dx) to the four neighbours


def _shifted(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """a at (y + dy, x + dx) for every (y, x); wraps at the border (callers clear it)."""
    return np.roll(a, (-dy, -dx), axis=(0, 1))


def _min_jump(d: np.ndarray, rel_step: float, min_step_m: float) -> np.ndarray:
    """The depth step (m) that counts as a jump at depth d: both detectors use it, so that a turn across a jump is
    an occluding edge and not a crease."""
    return np.maximum(min_step_m, rel_step * d)


def _clear_border(mask: np.ndarray, width: int) -> np.ndarray:
    mask[:width, :] = mask[-width:, :] = False
    mask[:, :width] = mask[:, -width:] = False
    return mask


def depth_edges(depth: np.ndarray, valid: np.ndarray, rel_step: float = 0.05, min_step_m: float = 0.3,
                smooth_ratio: float = 3.0) -> np.ndarray:
    """(H, W) bool: occluding edges on their foreground side. A pixel is one where a neighbour lies behind it by
    more than max(min_step_m, rel_step * depth) and by more than smooth_ratio times the depth change to the pixel
    on its other side.

    A surface seen at a grazing angle changes depth steadily from row to row, by metres far away; an occluding
    edge jumps. Empty neighbours are no evidence: they are the holes of a sparse view and the survey's extent.
    """
    d = np.where(valid, depth, np.nan).astype(np.float32)
    step = _min_jump(d, rel_step, min_step_m)
    out = np.zeros(d.shape, bool)
    with np.errstate(invalid="ignore"):  # NaN comparisons are False: empty pixels take no part
        for dy, dx in _NEIGHBOURS:
            jump = _shifted(d, dy, dx) - d
            other = _shifted(d, -dy, -dx)
            # the surface's own change: the other side nearer by as much (a slope); a farther or empty other
            # side (a thin pole, a hole) says nothing about it
            steady = np.where(other <= d, d - other, 0.0)
            out |= (jump > step) & (jump > smooth_ratio * steady)
    return _clear_border(out & valid, 1)


def crease_edges(normal: np.ndarray, valid: np.ndarray, depth: np.ndarray, angle_deg: float = 30.0,
                 smooth_deg: float = 10.0, rel_step: float = 0.05, min_step_m: float = 0.3) -> np.ndarray:
    """(H, W) bool: creases, where the normal turns by more than angle_deg from a pixel to the next while each
    side is smooth (its normal within smooth_deg of the pixel beyond) and the depth does not jump.

    The smooth sides keep out foliage and other rough surfaces, whose fitted normals scatter from pixel to pixel;
    a turn across a depth jump is an occluding edge (depth_edges), not a crease."""
    n = np.where(valid[..., None], normal, np.nan).astype(np.float32)
    d = np.where(valid, depth, np.nan).astype(np.float32)
    cos_turn, cos_smooth = np.cos(np.radians(angle_deg)), np.cos(np.radians(smooth_deg))
    dot = lambda a, b: np.einsum("hwk,hwk->hw", a, b)
    step = _min_jump(d, rel_step, min_step_m)
    out = np.zeros(valid.shape, bool)
    with np.errstate(invalid="ignore"):
        for dy, dx in _NEIGHBOURS[:2]:
            n_next, n_prev, n_beyond = _shifted(n, dy, dx), _shifted(n, -dy, -dx), _shifted(n, 2 * dy, 2 * dx)
            continuous = np.abs(_shifted(d, dy, dx) - d) < step
            out |= ((dot(n, n_next) < cos_turn) & (dot(n_prev, n) > cos_smooth) & (dot(n_next, n_beyond) > cos_smooth)
                    & continuous)
    return _clear_border(out & valid, 2)


def fitted_normals(view: RenderResult) -> np.ndarray:
    """(H, W) bool: pixels whose normal comes from a plane fitted to their window. Without one (too few points,
    or all in one row of a surface seen at a grazing angle) the renderer's normal faces the camera: no evidence
    of the surface's orientation, and a false crease where it meets fitted ones."""
    facing = np.einsum("hwk,hwk->hw", np.nan_to_num(view.normal_cam), -view.camera.ray_map())
    return view.valid & (facing < 1.0 - 1e-5)


def view_edges(view: RenderResult, method: str = "canny", geometric: bool = True, model: str | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Edge pixels (H, W) bool of a rendered view, of its appearance and, with geometric=True, of its geometry;
    and the gradient (H, W, 2) of its appearance (edges_and_gradient, `model` for its onnx method)."""
    mask, gradient = edges_and_gradient(fill_holes(view.gray, view.valid), method, valid=view.valid, model=model)
    mask &= view.valid
    if geometric:
        mask |= depth_edges(view.depth, view.valid) | crease_edges(view.normal_cam, fitted_normals(view), view.depth)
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
