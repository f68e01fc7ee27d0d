"""Whether the photo singles out the pose's camera position along the ground.

A repeating texture (paving tiles, zebra stripes, lane dashes) seen by a narrow camera fits the photo at
a row of camera positions a period apart: the refinement settles on whichever its start lay nearest, and
neither its residuals nor a shift of a few pixels tell them apart. The scan moves the camera centre over
a grid in the ground plane (rotation fixed), up to radius_m from the pose, and correlates the textured
pixels of the view rendered at the pose, fixed as 3D samples, with the photo at each offset (a Warp
kernel, kernels/shift_sums.py). The pose's own peak must stand clear of every separate one.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from roadreg.device import init_warp, resolve_device
from roadreg.render import RenderResult
from roadreg.render.params import camera_params, to_warp_struct
from roadreg.render.fill import fill_holes
from roadreg.similarity import normalised_clipped

SAMPLES = 5000  # textured pixels of the view kept as samples
GRADIENT_QUANTILE = 0.7  # the view's pixels with a normalised gradient above this quantile are textured
BLUR_PX, WINDOW_PX = 2.0, 8.0  # local_ncc's blur and window: the final scores are taken with these
COARSE_STEP_PX = 8.0  # the coarse grid's step moves the samples by about this much (median depth)
MAX_STEPS = 40  # coarse grid points a side of the pose at most: the step is at least radius_m / MAX_STEPS
FAR_PX = 24.0  # offsets that move the samples this far on average (twice the margin test's shift) are separate
REFINE_RIVALS = 8  # separate local maxima of the coarse grid refined
# A fine texture's peak is a few pixels wide: each grid is scored on images blurred by half its step, so that a
# peak between grid points still shows; each refinement halves the step (5 x 5 points) down to FINE_STEP_PX.
FINE_STEP_PX = 0.5


@dataclass(frozen=True)
class GroundScan:
    """score: the correlation at the pose's peak (the best offset within FAR_PX); rival: the best separate peak's
    (NaN: none); rival_offset_world: (3,) the camera centre's move to it (world, m), None without a rival;
    rival_px: the samples' mean image displacement there; offsets: how many offsets were scored."""

    score: float
    rival: float
    rival_offset_world: np.ndarray | None
    rival_px: float
    offsets: int

    @property
    def gap(self) -> float:
        """score minus rival; infinite without a rival."""
        return self.score - self.rival if np.isfinite(self.rival) else float("inf")


class _Samples:
    """The fixed samples on the device, shared by every blur's scorer: the 3D points that the view's pixels (rows,
    cols) show, in the camera frame of view.pose, those pixels, and the camera; `scored` counts offsets scored."""

    def __init__(self, view: RenderResult, rows: np.ndarray, cols: np.ndarray, device: str):
        wp = init_warp()
        T = view.pose.T_cam_from_world
        self.R = T[:3, :3]
        self.points_cam = view.xyz_world[rows, cols] @ self.R.T + T[:3, 3]
        self.rows, self.cols, self.device = rows, cols, device
        self.points = wp.array(self.points_cam.astype(np.float32), dtype=wp.vec3, device=device)
        self.pixels = wp.array(np.stack([cols, rows], 1).astype(np.float32), dtype=wp.vec2, device=device)
        self.cam = to_warp_struct(camera_params(view.camera))
        self.scored = 0


class _Scorer:
    """Correlation of the samples with the photo for camera-centre offsets in the world frame, at one blur:
    view_image and photo are the view (holes filled) and the photo, both normalised with it."""

    def __init__(self, samples: _Samples, view_image: np.ndarray, photo: np.ndarray):
        self.wp = init_warp()
        self.samples = samples
        device = samples.device
        self.values = self.wp.array(view_image[samples.rows, samples.cols].astype(np.float32), dtype=float,
                                    device=device)
        self.image = self.wp.array(np.ascontiguousarray(photo, np.float32), dtype=float, device=device)

    def __call__(self, offsets_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pearson correlation (M,) (-inf where fewer than half the samples stay in the photo) and the samples'
        mean image displacement (M,) px, for camera-centre offsets (M, 3) world."""
        from roadreg.kernels.shift_sums import SHIFT_SUM_TERMS, shift_sums

        wp, s = self.wp, self.samples
        offsets_cam = (np.asarray(offsets_world, np.float64) @ s.R.T).astype(np.float32)
        sums = wp.zeros((len(offsets_cam), SHIFT_SUM_TERMS), dtype=wp.float64, device=s.device)
        wp.launch(shift_sums, dim=len(offsets_cam),
                  inputs=[s.points, self.values, s.pixels, wp.array(offsets_cam, dtype=wp.vec3, device=s.device),
                          s.cam, self.image],
                  outputs=[sums], device=s.device)
        s.scored += len(offsets_cam)
        n, sa, sb, saa, sbb, sab, disp = sums.numpy().T
        with np.errstate(divide="ignore", invalid="ignore"):
            ma, mb = sa / n, sb / n
            var = (saa / n - ma * ma) * (sbb / n - mb * mb)
            r = (sab / n - ma * mb) / np.sqrt(var)
            mean_disp = disp / n
        return np.where((n >= 0.5 * len(s.rows)) & (var > 0), r, -np.inf), mean_disp


def ground_scan(view: RenderResult, photo: np.ndarray, up_world: np.ndarray, radius_m: float = 3.0,
                device: str | None = "cpu", seed: int = 0) -> GroundScan | None:
    """Scan the camera centre over the ground plane (perpendicular to up_world) around view.pose.

    view: rendered at the pose with view.camera; photo: (H, W) float gray seen by that camera. None when the
    view has too few textured pixels to scan."""
    device = resolve_device(device)
    inner = cv2.erode(view.valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    if inner.sum() < 100:
        return None
    filled = fill_holes(view.gray, view.valid)
    fine = normalised_clipped(filled, BLUR_PX, WINDOW_PX)
    mag = np.hypot(cv2.Sobel(fine, cv2.CV_32F, 1, 0), cv2.Sobel(fine, cv2.CV_32F, 0, 1))
    rows, cols = np.nonzero(inner & (mag > np.quantile(mag[inner], GRADIENT_QUANTILE)))
    if rows.size < 100:
        return None
    if rows.size > SAMPLES:
        keep = np.sort(np.random.default_rng(seed).choice(rows.size, SAMPLES, replace=False))
        rows, cols = rows[keep], cols[keep]
    samples = _Samples(view, rows, cols, device)
    px_per_m = float(np.median(view.camera.fx / samples.points_cam[:, 2]))
    step = max(COARSE_STEP_PX / px_per_m, radius_m / MAX_STEPS)
    scorers: dict[float, _Scorer] = {}

    def scorer(step_m: float) -> _Scorer:
        blur = max(BLUR_PX, 0.5 * step_m * px_per_m)
        if blur not in scorers:
            window = max(WINDOW_PX, 4.0 * blur)
            view_image = fine if blur == BLUR_PX else normalised_clipped(filled, blur, window)
            scorers[blur] = _Scorer(samples, view_image, normalised_clipped(photo, blur, window))
        return scorers[blur]

    axes = np.stack(_ground_axes(samples.R, up_world))
    n = int(np.ceil(radius_m / step))
    ij = np.stack(np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij"), -1).reshape(-1, 2)
    offsets = step * ij @ axes
    r, disp = scorer(step)(offsets)
    grid = r.reshape(2 * n + 1, 2 * n + 1)
    far = (disp >= FAR_PX).reshape(grid.shape)
    centre = int(np.argmax(np.where(far.ravel(), -np.inf, r)))
    score, _, _ = _refined(scorer, offsets[centre], step, axes, px_per_m)
    peaks = np.flatnonzero((far & _local_maxima(grid)).ravel())
    peaks = peaks[np.argsort(-r[peaks])][:REFINE_RIVALS]
    rival, rival_offset, rival_px = -np.inf, None, np.nan
    for k in peaks:
        value, offset, moved_px = _refined(scorer, offsets[k], step, axes, px_per_m)
        if moved_px >= FAR_PX and value > rival:
            rival, rival_offset, rival_px = value, offset, moved_px
    return GroundScan(float(score), float(rival) if np.isfinite(rival) else float("nan"), rival_offset,
                      float(rival_px), samples.scored)


def _ground_axes(R_cam_from_world: np.ndarray, up_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal world directions perpendicular to up: the camera's right, levelled, and across it."""
    up = np.asarray(up_world, np.float64) / np.linalg.norm(up_world)
    for axis in (R_cam_from_world[0], R_cam_from_world[2]):
        e1 = axis - up * (axis @ up)
        if np.linalg.norm(e1) > 1e-3:
            e1 /= np.linalg.norm(e1)
            return e1, np.cross(up, e1)
    raise AssertionError("a rotation's x and z axes cannot both be parallel to up")


def _local_maxima(grid: np.ndarray) -> np.ndarray:
    """Cells at least as high as their 8 neighbours (and finite)."""
    padded = np.pad(grid, 1, constant_values=-np.inf)
    h, w = grid.shape
    best = np.max([padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
                   for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx], axis=0)
    return np.isfinite(grid) & (grid >= best)


def _refined(scorer: Callable[[float], _Scorer], offset: np.ndarray, step: float, axes: np.ndarray, px_per_m: float
             ) -> tuple[float, np.ndarray, float]:
    """From a coarse grid point's offset (3,) world, 5 x 5 grids of half the step each time, each scored at its
    own blur, down to FINE_STEP_PX, then the best at the finest blur: (correlation, offset, displacement px)."""
    d = np.arange(-2, 3)
    while True:
        step /= 2
        offsets = offset + step * (np.stack(np.meshgrid(d, d, indexing="ij"), -1).reshape(-1, 2) @ axes)
        r, disp = scorer(step)(offsets)
        offset, moved = offsets[int(np.argmax(r))], float(disp[int(np.argmax(r))])
        if step * px_per_m <= FINE_STEP_PX:
            return float(r.max()), offset, moved
