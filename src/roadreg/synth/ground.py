"""The ground's texture: a raster of albedo and LiDAR reflectance painted with roads, markings and tiles.

Everything horizontal at ground level (road, sidewalk tops, plaza) takes its colour from
this map by world x, y, so the survey cloud and the photo see the same paint.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from roadreg.sampling import sample_at
from roadreg.synth.noise import noise_field

WHITE_PAINT = (0.80, 0.80, 0.76)
YELLOW_PAINT = (0.78, 0.62, 0.12)

SURFACES = {  # name: (linear albedo, reflectance, noise amplitude)
    "asphalt": ((0.075, 0.075, 0.078), 0.12, 0.35),
    "worn-asphalt": ((0.11, 0.105, 0.10), 0.16, 0.30),
    "bare-asphalt": ((0.09, 0.09, 0.092), 0.13, 0.04),
    "concrete": ((0.34, 0.33, 0.30), 0.35, 0.15),
    "grass": ((0.07, 0.13, 0.035), 0.45, 0.45),
    "gravel": ((0.22, 0.20, 0.17), 0.30, 0.40),
    "pavers": ((0.30, 0.22, 0.17), 0.33, 0.20),
}


@dataclass
class GroundMap:
    """Raster over [x0, x0 + W res) x [y0, y0 + H res); row i is y = y0 + (i + 0.5) res."""

    x0: float
    y0: float
    res: float
    albedo: np.ndarray  # (H, W, 3) float32 linear
    reflectance: np.ndarray  # (H, W) float32

    def sample(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear albedo (N, 3) and reflectance (N,) at scene-local points xy (N, 2)."""
        col = (xy[:, 0] - self.x0) / self.res - 0.5
        row = (xy[:, 1] - self.y0) / self.res - 0.5
        return (sample_at(self.albedo, col, row, border=cv2.BORDER_REPLICATE),
                sample_at(self.reflectance, col, row, border=cv2.BORDER_REPLICATE))


class GroundPainter:
    """Paints surfaces and markings onto a GroundMap; shapes in scene-local metres."""

    def __init__(self, half_extent: float, res: float, rng: np.random.Generator, base: str = "asphalt"):
        n = int(np.ceil(2 * half_extent / res))
        self.map = GroundMap(-half_extent, -half_extent, res, np.zeros((n, n, 3), np.float32), np.zeros((n, n), np.float32))
        self.rng = rng
        fine = noise_field(rng, (n, n), 0.25 / res)
        coarse = noise_field(rng, (n, n), 3.0 / res)
        grain = rng.uniform(-1.0, 1.0, (n, n)).astype(np.float32)
        self._texture = 0.45 * coarse + 0.35 * fine + 0.2 * grain
        self.fill(np.array([[-half_extent, -half_extent], [half_extent, -half_extent],
                            [half_extent, half_extent], [-half_extent, half_extent]]), base)

    def _window(self, polygons: list[np.ndarray]) -> tuple[tuple[slice, slice], np.ndarray]:
        """The polygons' bounding window in the raster and their antialiased coverage there."""
        m = self.map
        pts = [(np.asarray(p, np.float64) - [m.x0, m.y0]) / m.res for p in polygons]
        allp = np.concatenate(pts)
        h, w = m.reflectance.shape
        c0, r0 = np.clip(np.floor(allp.min(0)).astype(int) - 1, 0, [w, h])
        c1, r1 = np.clip(np.ceil(allp.max(0)).astype(int) + 2, 0, [w, h])
        mask = np.zeros((max(r1 - r0, 0), max(c1 - c0, 0)), np.uint8)
        if mask.size:
            shifted = [np.round((p - [c0, r0] - 0.5) * 4).astype(np.int32) for p in pts]  # 2 bits subpixel
            cv2.fillPoly(mask, shifted, 255, lineType=cv2.LINE_AA, shift=2)
        return (slice(r0, r1), slice(c0, c1)), mask.astype(np.float32) / 255.0

    def _blend(self, win: tuple[slice, slice], alpha: np.ndarray, albedo: np.ndarray, refl: np.ndarray) -> None:
        a = alpha[..., None]
        self.map.albedo[win] = self.map.albedo[win] * (1 - a) + albedo * a
        self.map.reflectance[win] = self.map.reflectance[win] * (1 - alpha) + refl * alpha

    def fill(self, polygon: np.ndarray, surface: str, tiles: float = 0.0, tint: float = 1.0) -> None:
        """Fill a polygon (N, 2) with a named surface; `tiles` > 0 draws a joint grid of that pitch."""
        rgb, refl, amp = SURFACES[surface]
        win, alpha = self._window([polygon])
        tex = 1.0 + amp * self._texture[win]
        if tiles > 0:
            rows, cols = np.mgrid[win[0], win[1]]
            x = self.map.x0 + (cols + 0.5) * self.map.res
            y = self.map.y0 + (rows + 0.5) * self.map.res
            joint = (np.mod(x, tiles) < 0.03) | (np.mod(y, tiles) < 0.03)
            tex = tex * np.where(joint, 0.55, 1.0)
        albedo = (tex * tint)[..., None] * np.asarray(rgb, np.float32)
        self._blend(win, alpha, albedo.astype(np.float32), (refl * tex).astype(np.float32))

    def paint(self, polygons: list[np.ndarray], colour=WHITE_PAINT, wear: float = 0.25) -> None:
        """Road paint (retroreflective: bright in intensity), worn by noise."""
        if not polygons:
            return
        win, alpha = self._window(polygons)
        alpha *= np.clip(1.0 - wear * (0.5 + 0.5 * self._texture[win]), 0.0, 1.0)
        albedo = np.broadcast_to(np.asarray(colour, np.float32), alpha.shape + (3,))
        self._blend(win, alpha, albedo, np.full(alpha.shape, 0.85, np.float32))


def rectangle(centre, length: float, width: float, heading: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle `length` along `heading` (rad from +x) and `width` across."""
    d = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-d[1], d[0]])
    c = np.asarray(centre, np.float64)
    hl, hw = 0.5 * length, 0.5 * width
    return np.array([c - hl * d - hw * n, c + hl * d - hw * n, c + hl * d + hw * n, c - hl * d + hw * n])


def dashed(p0, p1, width: float, dash: float, gap: float, phase: float = 0.0) -> list[np.ndarray]:
    """Rectangles of a dashed line from p0 to p1 (dash = 0: one solid line)."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    length = float(np.linalg.norm(p1 - p0))
    heading = float(np.arctan2(*(p1 - p0)[::-1]))
    d = (p1 - p0) / length
    if dash <= 0:
        return [rectangle(0.5 * (p0 + p1), length, width, heading)]
    out = []
    s = phase % (dash + gap)
    while s < length:
        e = min(s + dash, length)
        out.append(rectangle(p0 + d * 0.5 * (s + e), e - s, width, heading))
        s += dash + gap
    return out


def arrow(tip, heading: float, length: float = 5.0, width: float = 0.15, turn: int = 0) -> list[np.ndarray]:
    """A lane arrow pointing along `heading` with its tip at `tip`; turn -1/0/1: left/straight/right."""
    d = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-d[1], d[0]])
    tip = np.asarray(tip, np.float64)
    head_len, head_w = 1.2, 0.9
    base = tip - d * head_len
    shapes = [np.array([tip, base - n * head_w / 2 * 1.0, base + n * head_w / 2 * 1.0])]
    shaft_w = 3 * width
    if turn == 0:
        shapes.append(rectangle(base - d * (length - head_len) / 2, length - head_len, shaft_w, heading))
    else:
        side = -turn
        start = tip - d * length
        shapes.append(rectangle(start + d * (length * 0.6) / 2, length * 0.6, shaft_w, heading))
        elbow = start + d * length * 0.6
        arm_tip = elbow + n * side * 1.6
        shapes.append(rectangle(0.5 * (elbow + arm_tip) - d * 0, 1.6, shaft_w, heading + np.pi / 2))
        shapes.append(np.array([arm_tip + n * side * 0.9, arm_tip - d * 0.5, arm_tip + d * 0.5 + d * 0.0]))
    return shapes
