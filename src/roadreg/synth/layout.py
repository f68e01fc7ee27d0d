"""A scene's plan: ground paint plus lists of object specs, and the helpers presets draw roads with."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roadreg.synth.ground import YELLOW_PAINT, GroundPainter, arrow, dashed, rectangle
from roadreg.synth.objects import (
    CAR_COLOURS,
    WALL_COLOURS,
    Block,
    Building,
    Car,
    Pole,
    Tree,
)

LANE_W = 3.3


@dataclass
class Layout:
    painter: GroundPainter
    rng: np.random.Generator
    buildings: list[Building] = field(default_factory=list)
    trees: list[Tree] = field(default_factory=list)
    poles: list[Pole] = field(default_factory=list)
    blocks: list[Block] = field(default_factory=list)
    parking: list[Car] = field(default_factory=list)  # parked cars: each in the survey, the photo, or both
    traffic: list[Car] = field(default_factory=list)  # cars in lanes: only ever in one of the two
    mounts: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # camera pole xy, look-at xy

    def tree(self, xy, size: float = 1.0) -> None:
        r = self.rng
        self.trees.append(Tree((float(xy[0]), float(xy[1])), float(r.uniform(2.2, 3.5) * size),
                               float(r.uniform(2.0, 3.2) * size), int(r.integers(1 << 31))))

    def building(self, centre, size, yaw: float, height: float | None = None) -> None:
        r = self.rng
        pitch_u, pitch_v = float(r.uniform(2.4, 4.0)), float(r.uniform(3.0, 3.6))
        self.buildings.append(Building(
            (float(centre[0]), float(centre[1])), (float(size[0]), float(size[1])), float(yaw),
            float(height if height is not None else r.uniform(7.0, 22.0)),
            WALL_COLOURS[int(r.integers(len(WALL_COLOURS)))],
            (pitch_u, pitch_v, float(r.uniform(0.35, 0.65) * pitch_u), float(r.uniform(0.4, 0.6) * pitch_v)),
        ))

    def car(self, xy, yaw: float, parked: bool) -> None:
        r = self.rng
        car = Car((float(xy[0]), float(xy[1])), float(yaw + r.uniform(-0.03, 0.03)),
                  CAR_COLOURS[int(r.integers(len(CAR_COLOURS)))], float(r.uniform(4.0, 5.0)), float(r.uniform(1.7, 1.95)))
        (self.parking if parked else self.traffic).append(car)


def road(layout: Layout, start, end, lanes_each_way: int, stop_lines: tuple[bool, bool] = (False, False),
         crosswalks: tuple[bool, bool] = (False, False), arrows: bool = True, parking_lane: bool = False) -> float:
    """Asphalt with edge lines, dashed lane lines and a double yellow centre line; returns the half width.

    The road runs from `start` to `end` (xy); stop lines, crosswalks and arrows go at either end.
    """
    p = layout.painter
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    d = (end - start) / np.linalg.norm(end - start)
    n = np.array([-d[1], d[0]])
    heading = float(np.arctan2(d[1], d[0]))
    length = float(np.linalg.norm(end - start))
    half = lanes_each_way * LANE_W + (2.4 if parking_lane else 0.3)
    p.fill(rectangle(0.5 * (start + end), length, 2 * half, heading), "asphalt")
    centre, lines = [], []
    for side in (-1, 1):
        centre += dashed(start + n * side * 0.12, end + n * side * 0.12, 0.12, 0, 0)
        for k in range(1, lanes_each_way):
            off = n * side * (0.12 + k * LANE_W)
            lines += dashed(start + off, end + off, 0.12, 3.0, 6.0, phase=float(layout.rng.uniform(0, 9)))
        edge = n * side * (lanes_each_way * LANE_W + 0.15)
        lines += dashed(start + edge, end + edge, 0.15, 0, 0)
    p.paint(centre, YELLOW_PAINT)
    white = lines
    for e, (stop, walk) in enumerate(zip(stop_lines, crosswalks)):
        endpoint, inward = (start, d) if e == 0 else (end, -d)
        if walk:
            for k in np.arange(-half + 0.5, half - 0.3, 1.0):
                white.append(rectangle(endpoint + inward * 2.5 + n * (k + 0.25), 3.0, 0.5, heading))
        if stop:
            # the stop line spans the lanes arriving at this end, behind the crosswalk
            sign = 1 if e == 0 else -1
            centre = endpoint + inward * 5.0 + n * sign * 0.5 * lanes_each_way * LANE_W
            white.append(rectangle(centre, 0.4, lanes_each_way * LANE_W, heading))
            if arrows and length > 30:
                for k in range(lanes_each_way):
                    lane_c = endpoint + inward * 9.0 + n * sign * (0.12 + (k + 0.5) * LANE_W)
                    turn = int(layout.rng.integers(-1, 2)) if k == 0 else 0
                    white += arrow(lane_c, heading + (np.pi if e == 1 else 0.0) + np.pi, turn=turn)
    p.paint(white)
    return half


def sidewalk_blocks(layout: Layout, polygon_centre, size, yaw: float = 0.0, tiles: float = 0.5) -> None:
    """A raised sidewalk slab (15 cm kerb) with a tile grid painted on its top."""
    layout.blocks.append(Block((float(polygon_centre[0]), float(polygon_centre[1])), (float(size[0]), float(size[1])), yaw))
    layout.painter.fill(rectangle(polygon_centre, size[0], size[1], yaw), "concrete", tiles=tiles)


def row(start, end, spacing: float, jitter: float, rng: np.random.Generator) -> list[np.ndarray]:
    """Points along a segment about `spacing` apart (trees, poles, parking slots)."""
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    length = float(np.linalg.norm(end - start))
    n = max(1, int(length / spacing))
    s = (np.arange(n) + 0.5) / n
    s = np.clip(s + rng.uniform(-jitter, jitter, n) / max(length, 1e-9), 0, 1)
    return [start + (end - start) * v for v in s]
