"""The scene presets: each a function (layout, half_extent) that plans a scene from layout.rng."""
from __future__ import annotations

import numpy as np

from roadreg.errors import InputError
from roadreg.synth.ground import GroundPainter, dashed, rectangle
from roadreg.synth.layout import LANE_W, Layout, road, row, sidewalk_blocks
from roadreg.synth.objects import SIGN_COLOURS, Block, Pole


def _sign(layout: Layout, xy, yaw: float) -> None:
    r = layout.rng
    colour = SIGN_COLOURS[int(r.integers(len(SIGN_COLOURS)))]
    layout.poles.append(Pole((float(xy[0]), float(xy[1])), float(r.uniform(3.0, 4.0)), colour, yaw))


def _light(layout: Layout, xy, yaw: float) -> None:
    layout.poles.append(Pole((float(xy[0]), float(xy[1])), float(layout.rng.uniform(7.0, 9.0)), None, yaw,
                             arm=float(layout.rng.uniform(1.5, 3.0))))


def _parked_row(layout: Layout, start, end, heading: float) -> None:
    for xy in row(start, end, 6.0, 0.5, layout.rng):
        if layout.rng.uniform() < 0.8:
            layout.car(xy, heading, parked=True)


def _traffic(layout: Layout, start, end, heading: float, count: int) -> None:
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    for s in layout.rng.uniform(0, 1, count):
        layout.car(start + (end - start) * s, heading, parked=False)


def intersection(layout: Layout, half: float) -> None:
    r = layout.rng
    lanes = int(r.integers(1, 3))
    w = lanes * LANE_W + 0.3
    corner = w + 4.5  # sidewalk outer edge
    for axis in (0, 1):
        d = np.eye(2)[axis]
        n = np.eye(2)[1 - axis]
        for sgn in (-1, 1):
            road(layout, sgn * d * w, sgn * d * half, lanes, stop_lines=(True, False), crosswalks=(True, False))
            for s_lane in range(lanes):
                off = (0.12 + (s_lane + 0.5) * LANE_W)
                _traffic(layout, sgn * d * (w + 12) + n * off * sgn, sgn * d * half * 0.9 + n * off * sgn,
                         float(np.arctan2(-sgn * d[1], -sgn * d[0])), 2)
    layout.painter.fill(rectangle((0, 0), 2 * w, 2 * w, 0.0), "asphalt")
    for sx in (-1, 1):
        for sy in (-1, 1):
            c = np.array([sx * (w + half) / 2, sy * (w + half) / 2])
            sidewalk_blocks(layout, c, (half - w, half - w))
            for k in range(int(r.integers(1, 3))):
                along = r.uniform(0.3, 0.8) * (half - corner)
                bc = np.array([sx * (corner + 6 + along * 0.3), sy * (corner + 6 + r.uniform(0, 8))])
                layout.building(bc + [sx * k * 14, 0], (r.uniform(9, 14), r.uniform(9, 14)), float(r.uniform(-0.05, 0.05)))
            for xy in row((sx * (w + 8), sy * (w + 1.5)), (sx * half * 0.95, sy * (w + 1.5)), 9.0, 1.5, r):
                layout.tree(xy)
            _sign(layout, (sx * (w + 0.6), sy * (w + 0.6)), float(np.arctan2(-sy, -sx)))
            _light(layout, (sx * (w + 1.0), sy * (w + 3.0)), np.pi / 2 if sy < 0 else -np.pi / 2)
            layout.mounts.append((np.array([sx * (w + 0.9), sy * (w + 8.0 + r.uniform(0, 6))]), np.zeros(2)))


def straight_road(layout: Layout, half: float) -> None:
    r = layout.rng
    lanes = int(r.integers(1, 3))
    w = road(layout, (-half, 0), (half, 0), lanes, parking_lane=True)
    xc = float(r.uniform(-10, 10))
    walk = [rectangle((xc, k + 0.25), 3.0, 0.5, 0.0) for k in np.arange(-w + 0.5, w - 0.3, 1.0)]
    layout.painter.paint([rectangle(q.mean(0), 0.5, 3.0, np.pi / 2) for q in walk])
    for sy in (-1, 1):
        sidewalk_blocks(layout, (0, sy * (w + 2.5)), (2 * half, 5.0), tiles=float(r.choice([0.4, 0.5, 0.6])))
        _parked_row(layout, (-half * 0.9, sy * (w - 1.2)), (half * 0.9, sy * (w - 1.2)), 0.0)
        for s_lane in range(lanes):
            off = sy * (0.12 + (s_lane + 0.5) * LANE_W)
            _traffic(layout, (-half * 0.8, off), (half * 0.8, off), 0.0 if sy < 0 else np.pi, 2)
        x = -half + 2
        while x < half - 8:
            width = float(r.uniform(10, 20))
            layout.building((x + width / 2, sy * (w + 5.0 + 6.0)), (width - 0.5, 12.0), 0.0)
            x += width
        for xy in row((-half * 0.95, sy * (w + 1.2)), (half * 0.95, sy * (w + 1.2)), 10.0, 2.0, r):
            layout.tree(xy, size=0.9)
        for xy in row((-half * 0.9, sy * (w + 0.5)), (half * 0.9, sy * (w + 0.5)), 25.0, 3.0, r):
            _light(layout, xy, -sy * np.pi / 2)
        _sign(layout, (xc + sy * 3.0, sy * (w + 0.5)), sy * np.pi / 2)
        layout.mounts.append((np.array([float(r.uniform(-15, 15)), sy * (w + 0.8)]),
                              np.array([float(r.uniform(-30, 30)), 0.0])))


def campus(layout: Layout, half: float) -> None:
    r = layout.rng
    p = layout.painter
    paths = []
    for k in range(3):
        a = np.array([r.uniform(-half, half), -half])
        b = np.array([r.uniform(-half, half), half])
        if k == 1:
            a, b = np.array([-half, r.uniform(-half / 2, half / 2)]), np.array([half, r.uniform(-half / 2, half / 2)])
        paths.append((a, b))
        p.fill(rectangle(0.5 * (a + b), float(np.linalg.norm(b - a)), 3.5, float(np.arctan2(*(b - a)[::-1]))),
               "pavers", tiles=0.3)
        for xy in row(a, b, 7.0, 1.0, r):
            n = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
            layout.tree(xy + n * r.choice([-1, 1]) * r.uniform(0.5, 2.5), size=1.1)
    road(layout, (-half, -half * 0.7), (half, -half * 0.7), 1, parking_lane=True, arrows=False)
    _parked_row(layout, (-half * 0.6, -half * 0.7 - 2.2), (half * 0.6, -half * 0.7 - 2.2), 0.0)
    for k in range(int(r.integers(3, 6))):
        c = r.uniform(-half * 0.7, half * 0.7, 2)
        layout.building(c, (r.uniform(15, 30), r.uniform(12, 20)), float(r.uniform(-0.4, 0.4)), float(r.uniform(8, 18)))
    # poles on open lawn: clear of trees and buildings, looking at a point along a path
    for xy in r.uniform(-half * 0.8, half * 0.8, (60, 2)):
        if any(np.hypot(xy[0] - t.xy[0], xy[1] - t.xy[1]) < 6.0 for t in layout.trees):
            continue
        if any(np.all(np.abs(xy - b.centre) < 0.5 * np.array(b.size) + 3.0) for b in layout.buildings):
            continue
        a, b = paths[int(r.integers(len(paths)))]
        layout.mounts.append((xy, a + (b - a) * r.uniform(0.3, 0.7)))
    for xy in r.uniform(-half * 0.9, half * 0.9, (6, 2)):
        _light(layout, xy, float(r.uniform(0, 2 * np.pi)))


def parking_lot(layout: Layout, half: float) -> None:
    r = layout.rng
    p = layout.painter
    stall_w, stall_l = 2.6, 5.2
    rows_y = np.arange(-half * 0.6, half * 0.6, 2 * stall_l + 7.0)
    lines = []
    for y in rows_y:
        xs = np.arange(-half * 0.7, half * 0.7, stall_w)
        for side in (-1, 1):
            for x in xs:
                lines += dashed((x, y), (x, y + side * stall_l), 0.12, 0, 0)
                if r.uniform() < 0.7:
                    layout.car((x + stall_w / 2, y + side * stall_l / 2), np.pi / 2 * side, parked=True)
        lines += dashed((xs[0], y), (xs[-1], y), 0.12, 0, 0)
        layout.blocks.append(Block((float(xs[-1] + 4), float(y)), (3.0, 2 * stall_l), 0.0))
        layout.tree((xs[-1] + 4, y))
        _light(layout, (xs[0] - 2, y), 0.0)
    p.paint(lines)
    y_b = half * 0.8
    sidewalk_blocks(layout, (0, y_b - 3), (2 * half, 4.0))
    x = -half
    while x < half - 10:
        width = float(r.uniform(15, 30))
        layout.building((x + width / 2, y_b + 6), (width - 1, 10.0), 0.0, float(r.uniform(6, 12)))
        x += width
    for k in range(3):
        layout.mounts.append((np.array([r.uniform(-half * 0.6, half * 0.6), y_b - 4.5]),
                              np.array([r.uniform(-20, 20), rows_y.mean()])))


def plaza(layout: Layout, half: float) -> None:
    r = layout.rng
    p = layout.painter
    sq = half * 0.6
    sidewalk_blocks(layout, (0, 0), (2 * sq, 2 * sq), tiles=0.6)
    # paver bands at irregular spacing, so that no small shift maps the pattern onto itself
    for axis, tint in ((0, 0.8), (1, 1.2)):
        k = -sq + float(r.uniform(0, 3))
        while k < sq:
            width = float(r.uniform(0.6, 2.0))
            centre = (k, 0.0) if axis == 0 else (0.0, k)
            size = (width, 2 * sq) if axis == 0 else (2 * sq, width)
            p.fill(rectangle(centre, size[0], size[1], 0.0), "pavers", tiles=0.3, tint=tint)
            k += float(r.uniform(3.0, 9.0))

    layout.blocks.append(Block((0.0, 0.0), (6.0, 6.0), float(r.uniform(0, np.pi / 2)), 0.6))
    for xy in r.uniform(-sq * 0.8, sq * 0.8, (8, 2)):
        if np.linalg.norm(xy) > 6:
            layout.blocks.append(Block((float(xy[0]), float(xy[1])), (2.0, 2.0), 0.0, 0.5))
            layout.tree(xy)
    for side in range(4):
        yaw = side * np.pi / 2
        d = np.array([np.cos(yaw), np.sin(yaw)])
        n = np.array([-d[1], d[0]])
        for k in np.arange(-sq, sq, 18.0):
            layout.building(d * (sq + 9) + n * (k + 9), (12.0, 16.0), yaw)
        layout.mounts.append((d * (sq - 1.0) + n * r.uniform(-sq / 2, sq / 2), -d * 10))
    road(layout, (-half, -sq - 4), (half, -sq - 4), 1, arrows=False)


def low_texture(layout: Layout, half: float) -> None:
    """Bare, freshly laid asphalt to the horizon: the camera sees nothing to register on."""
    layout.painter.fill(rectangle((0, 0), 2 * half, 2 * half, 0.0), "bare-asphalt")
    for k in range(3):
        layout.mounts.append((layout.rng.uniform(-10, 10, 2), layout.rng.uniform(-20, 20, 2)))


PRESETS = {
    "intersection": intersection, "straight-road": straight_road, "campus": campus,
    "parking-lot": parking_lot, "plaza": plaza, "low-texture": low_texture,
}


def plan_scene(preset: str, seed: int, half_extent: float, ground_res: float) -> Layout:
    """The layout of preset `preset` drawn with `seed` (same seed, same plan)."""
    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r}; expected one of {', '.join(PRESETS)}")
    rng = np.random.default_rng([seed, sorted(PRESETS).index(preset)])
    base = "bare-asphalt" if preset == "low-texture" else ("grass" if preset == "campus" else "worn-asphalt")
    layout = Layout(GroundPainter(half_extent + 20.0, ground_res, rng, base=base), rng)
    PRESETS[preset](layout, half_extent)
    return layout
