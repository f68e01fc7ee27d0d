"""Street furniture and buildings as mesh parts: each spec is plain data, `add_*` puts it in a TriMesh."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadreg.synth.mesh import (
    CONE,
    FACADE,
    FOLIAGE,
    GLASS,
    GROUND,
    PLAIN,
    Material,
    TriMesh,
    add_blob,
    add_box,
    add_cone,
    add_cylinder,
    add_quad,
)

GROUND_TOP = Material(GROUND)
CONCRETE = Material(PLAIN, (0.42, 0.41, 0.38), 0.4)
METAL = Material(PLAIN, (0.35, 0.36, 0.37), 0.5)
DARK_METAL = Material(PLAIN, (0.06, 0.06, 0.065), 0.3)
BARK = Material(PLAIN, (0.12, 0.08, 0.05), 0.35)
TYRE = Material(PLAIN, (0.03, 0.03, 0.03), 0.1)
CAR_GLASS = Material(GLASS, (0.02, 0.025, 0.03), 0.05)
CONE_ORANGE = Material(CONE, (0.85, 0.22, 0.02), 0.9)
SIGN_COLOURS = [(0.6, 0.04, 0.03), (0.03, 0.12, 0.5), (0.8, 0.8, 0.78), (0.75, 0.6, 0.03), (0.04, 0.35, 0.1)]
CAR_COLOURS = [(0.7, 0.7, 0.7), (0.05, 0.05, 0.05), (0.8, 0.8, 0.82), (0.45, 0.03, 0.02), (0.04, 0.1, 0.35),
               (0.25, 0.26, 0.28), (0.6, 0.5, 0.3), (0.1, 0.25, 0.12)]
WALL_COLOURS = [(0.55, 0.52, 0.46), (0.45, 0.2, 0.12), (0.62, 0.6, 0.55), (0.3, 0.3, 0.32), (0.6, 0.45, 0.3)]


@dataclass(frozen=True)
class Building:
    centre: tuple[float, float]
    size: tuple[float, float]
    yaw: float
    height: float
    wall: tuple[float, float, float]
    windows: tuple[float, float, float, float]  # pitch along, pitch up, width, height (m)


@dataclass(frozen=True)
class Tree:
    xy: tuple[float, float]
    trunk_height: float
    canopy_radius: float
    seed: int


@dataclass(frozen=True)
class Pole:
    xy: tuple[float, float]
    height: float
    sign_colour: tuple[float, float, float] | None  # a square sign facing `sign_yaw`, or none
    sign_yaw: float = 0.0
    arm: float = 0.0  # a street-light arm of this length at the top, towards sign_yaw


@dataclass(frozen=True)
class Car:
    xy: tuple[float, float]
    yaw: float
    colour: tuple[float, float, float]
    length: float = 4.5
    width: float = 1.8


@dataclass(frozen=True)
class Block:
    """A raised slab (sidewalk, island, planter): GROUND-textured top, concrete sides."""
    centre: tuple[float, float]
    size: tuple[float, float]
    yaw: float = 0.0
    height: float = 0.15


def add_building(mesh: TriMesh, b: Building) -> None:
    obj = mesh.new_object()
    wall = Material(FACADE, b.wall, 0.35, b.windows)
    roof = Material(PLAIN, (0.2, 0.2, 0.21), 0.25)
    add_box(mesh, b.centre, 0.0, b.height, b.size, b.yaw, wall, roof, obj)


def add_tree(mesh: TriMesh, t: Tree) -> None:
    obj = mesh.new_object()
    rng = np.random.default_rng(t.seed)
    add_cylinder(mesh, t.xy, 0.0, t.trunk_height + 0.5 * t.canopy_radius, 0.12 + 0.03 * t.canopy_radius, BARK,
                 segments=10, obj=obj, top=False)
    green = tuple(float(v) for v in np.array([0.06, 0.12, 0.03]) * rng.uniform(0.7, 1.3))
    centre = (t.xy[0], t.xy[1], t.trunk_height + 0.8 * t.canopy_radius)
    add_blob(mesh, centre, (t.canopy_radius, t.canopy_radius, 0.85 * t.canopy_radius), Material(FOLIAGE, green, 0.5),
             rng, obj=obj)


def add_pole(mesh: TriMesh, p: Pole) -> None:
    obj = mesh.new_object()
    add_cylinder(mesh, p.xy, 0.0, p.height, 0.07, METAL, segments=12, obj=obj)
    d = np.array([np.cos(p.sign_yaw), np.sin(p.sign_yaw), 0.0])
    side = np.array([-d[1], d[0], 0.0])
    base = np.array([p.xy[0], p.xy[1], 0.0])
    if p.sign_colour is not None:
        c = base + d * 0.09 + [0, 0, 2.6]
        half = 0.35
        corners = [c - side * half - [0, 0, half], c + side * half - [0, 0, half],
                   c + side * half + [0, 0, half], c - side * half + [0, 0, half]]
        add_quad(mesh, np.array(corners), Material(PLAIN, p.sign_colour, 0.95), obj)
    if p.arm > 0:
        mid = base + d * 0.5 * p.arm
        add_box(mesh, mid[:2], p.height - 0.12, p.height, (p.arm, 0.12), p.sign_yaw, METAL, None, obj)
        head = base + d * p.arm
        add_box(mesh, head[:2], p.height - 0.25, p.height - 0.05, (0.6, 0.3), p.sign_yaw, DARK_METAL, None, obj)


def add_car(mesh: TriMesh, c: Car) -> None:
    obj = mesh.new_object()
    body = Material(PLAIN, c.colour, 0.6)
    d = np.array([np.cos(c.yaw), np.sin(c.yaw)])
    n = np.array([-d[1], d[0]])
    xy = np.asarray(c.xy, np.float64)
    add_box(mesh, xy, 0.3, 0.95, (c.length, c.width), c.yaw, body, body, obj)
    cabin = xy - d * 0.2
    add_box(mesh, cabin, 0.95, 1.45, (0.55 * c.length, 0.92 * c.width), c.yaw, CAR_GLASS, body, obj)
    for s in (-1, 1):
        for f in (-1, 1):
            w = xy + d * f * 0.32 * c.length + n * s * 0.42 * c.width
            add_box(mesh, w, 0.0, 0.62, (0.62, 0.22), c.yaw, TYRE, TYRE, obj)


def add_block(mesh: TriMesh, b: Block) -> None:
    add_box(mesh, b.centre, 0.0, b.height, b.size, b.yaw, CONCRETE, GROUND_TOP, mesh.new_object())


def add_traffic_cone(mesh: TriMesh, base_xyz: np.ndarray, height: float = 0.7, radius: float = 0.17) -> None:
    """A traffic cone whose base centre (its ground-truth point) is base_xyz."""
    add_cone(mesh, base_xyz[:2], float(base_xyz[2]), radius, height, CONE_ORANGE, obj=mesh.new_object())


def add_ground(mesh: TriMesh, half_extent: float) -> None:
    h = half_extent
    add_quad(mesh, np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]), GROUND_TOP)


def add_camera_pole(mesh: TriMesh, centre: np.ndarray, forward_xy: np.ndarray) -> None:
    """The pole the camera hangs on, just behind it (out of its view)."""
    f = np.asarray(forward_xy, np.float64) / np.linalg.norm(forward_xy)
    xy = centre[:2] - f * 0.4
    obj = mesh.new_object()
    add_cylinder(mesh, xy, 0.0, centre[2] + 0.6, 0.1, METAL, segments=12, obj=obj)
