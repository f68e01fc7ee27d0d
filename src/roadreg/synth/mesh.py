"""The synthetic scene as one triangle mesh with a material and a texture frame per face.

Coordinates are scene-local metres (z up, ground at z = 0); the scene folder adds a
UTM-sized origin when it writes world coordinates.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Material kinds: how materials.py colours a hit.
GROUND, PLAIN, FACADE, FOLIAGE, GLASS, CONE = range(6)


@dataclass(frozen=True)
class Material:
    kind: int
    rgb: tuple[float, float, float] = (0.5, 0.5, 0.5)  # linear albedo
    reflectance: float = 0.3  # LiDAR reflectance in [0, 1]
    param: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # FACADE: window pitch u, v and size u, v


@dataclass
class TriMesh:
    """Faces with per-face material and a (origin, u axis, v axis) frame for 2D textures."""

    vertices: list = field(default_factory=list)
    normals: list = field(default_factory=list)  # per vertex, for smooth shading
    faces: list = field(default_factory=list)
    face_material: list = field(default_factory=list)
    face_frame: list = field(default_factory=list)  # (F, 3, 3): origin, u axis, v axis
    face_object: list = field(default_factory=list)
    materials: list = field(default_factory=list)
    _n_vertices: int = 0
    _n_objects: int = 0

    def new_object(self) -> int:
        self._n_objects += 1
        return self._n_objects - 1

    def material_index(self, material: Material) -> int:
        if material not in self.materials:
            self.materials.append(material)
        return self.materials.index(material)

    def add(self, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, material: Material,
            frame: np.ndarray | None = None, obj: int = -1) -> None:
        """Append faces (F, 3) indexing `vertices` (V, 3); frame (3, 3) or (F, 3, 3), default world xy."""
        vertices = np.asarray(vertices, np.float64)
        faces = np.asarray(faces, np.int64)
        if frame is None:
            frame = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
        frame = np.broadcast_to(np.asarray(frame, np.float64), (faces.shape[0], 3, 3))
        self.vertices.append(vertices)
        self.normals.append(np.asarray(normals, np.float64))
        self.faces.append(faces + self._n_vertices)
        self.face_material.append(np.full(faces.shape[0], self.material_index(material), np.int32))
        self.face_frame.append(frame)
        self.face_object.append(np.full(faces.shape[0], obj, np.int32))
        self._n_vertices += vertices.shape[0]

    def arrays(self) -> MeshArrays:
        return MeshArrays(
            vertices=np.concatenate(self.vertices), normals=np.concatenate(self.normals),
            faces=np.concatenate(self.faces), face_material=np.concatenate(self.face_material),
            face_frame=np.concatenate(self.face_frame), face_object=np.concatenate(self.face_object),
            materials=list(self.materials),
        )


@dataclass(frozen=True)
class MeshArrays:
    vertices: np.ndarray  # (V, 3) float64, scene-local
    normals: np.ndarray  # (V, 3) unit vertex normals
    faces: np.ndarray  # (F, 3) int64
    face_material: np.ndarray  # (F,) index into materials
    face_frame: np.ndarray  # (F, 3, 3)
    face_object: np.ndarray  # (F,) object id, -1 for the static ground
    materials: list


def _rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def add_box(mesh: TriMesh, centre_xy, z0: float, z1: float, size_xy, yaw: float, side: Material,
            top: Material | None = None, obj: int = -1) -> None:
    """An upright box; side faces get a (along-wall, up) texture frame starting at their left corner."""
    R = _rot_z(yaw)
    hx, hy = 0.5 * size_xy[0], 0.5 * size_xy[1]
    c = np.array([centre_xy[0], centre_xy[1], 0.0])
    corners = [np.array(p) for p in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]
    for k in range(4):  # counter-clockwise seen from above: outward normals
        a, b = corners[k], corners[(k + 1) % 4]
        pa = R @ np.array([a[0], a[1], 0.0]) + c
        pb = R @ np.array([b[0], b[1], 0.0]) + c
        verts = np.array([pa + [0, 0, z0], pb + [0, 0, z0], pb + [0, 0, z1], pa + [0, 0, z1]])
        u = (pb - pa) / np.linalg.norm(pb - pa)
        n = np.array([u[1], -u[0], 0.0])  # u x z for a horizontal u
        frame = np.array([pa + [0, 0, z0], u, [0.0, 0.0, 1.0]])
        mesh.add(verts, [[0, 1, 2], [0, 2, 3]], np.tile(n, (4, 1)), side, frame, obj)
    top_corners = np.array([R @ np.array([p[0], p[1], 0.0]) + c + [0, 0, z1] for p in corners])
    mesh.add(top_corners, [[0, 1, 2], [0, 2, 3]], np.tile([0.0, 0, 1], (4, 1)), top or side, None, obj)


def add_cylinder(mesh: TriMesh, centre_xy, z0: float, z1: float, radius: float, material: Material,
                 segments: int = 20, obj: int = -1, top: bool = True) -> None:
    """An upright cylinder with smooth side normals; texture frame (arc length, height)."""
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], 1)
    c = np.array([centre_xy[0], centre_xy[1], 0.0])
    verts = np.concatenate([c + radius * ring + [0, 0, z0], c + radius * ring + [0, 0, z1]])
    k = np.arange(segments)
    k1 = (k + 1) % segments
    faces = np.concatenate([np.stack([k, k1, k1 + segments], 1), np.stack([k, k1 + segments, k + segments], 1)])
    frame = np.array([c + [0, 0, z0], [1.0, 0, 0], [0.0, 0, 1]])
    mesh.add(verts, faces, np.concatenate([ring, ring]), material, frame, obj)
    if top:
        cap = np.concatenate([c[None] + [0, 0, z1], c + radius * ring + [0, 0, z1]])
        mesh.add(cap, np.stack([np.zeros(segments, int), k + 1, k1 + 1], 1), np.tile([0.0, 0, 1], (segments + 1, 1)),
                 material, None, obj)


def add_cone(mesh: TriMesh, base_xy, z0: float, radius: float, height: float, material: Material,
             segments: int = 32, obj: int = -1) -> None:
    """An upright cone standing on z0 (a traffic cone's body), smooth normals."""
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], 1)
    c = np.array([base_xy[0], base_xy[1], z0])
    slope = radius / height
    n_ring = np.concatenate([ring[:, :2], np.full((segments, 1), slope)], 1)
    n_ring /= np.linalg.norm(n_ring, axis=1, keepdims=True)
    verts = np.concatenate([c + radius * ring, c[None] + [0, 0, height]])
    k = np.arange(segments)
    faces = np.stack([k, (k + 1) % segments, np.full(segments, segments)], 1)
    normals = np.concatenate([n_ring, [[0.0, 0.0, 1.0]]])
    mesh.add(verts, faces, normals, material, np.array([c, [1.0, 0, 0], [0.0, 0, 1]]), obj)


def add_blob(mesh: TriMesh, centre, radii, material: Material, rng: np.random.Generator, lumpiness: float = 0.15,
             rings: int = 10, segments: int = 20, obj: int = -1) -> None:
    """A lumpy ellipsoid (a tree canopy or a bush): a UV sphere with radial noise."""
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    unit = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
    bump = 1.0 + lumpiness * rng.uniform(-1.0, 1.0, unit.shape[0])
    verts = np.asarray(centre) + unit * np.asarray(radii) * bump[:, None]
    normals = unit / np.asarray(radii)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    faces = []
    for i in range(rings):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces += [[a, c, b], [b, c, d]]
    mesh.add(verts, np.array(faces), normals, material, None, obj)


def add_quad(mesh: TriMesh, corners: np.ndarray, material: Material, obj: int = -1) -> None:
    """A flat quad (a sign panel, the ground), seen from both sides; corners (4, 3) in order."""
    corners = np.asarray(corners, np.float64)
    u = corners[1] - corners[0]
    v = corners[3] - corners[0]
    n = np.cross(u, v)
    n /= np.linalg.norm(n)
    frame = np.array([corners[0], u / np.linalg.norm(u), v / np.linalg.norm(v)])
    mesh.add(corners, [[0, 1, 2], [0, 2, 3]], np.tile(n, (4, 1)), material, frame, obj)
