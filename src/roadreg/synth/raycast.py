"""Ray casting the scene mesh (first hits, shadow tests) with the Warp kernel kernels/raycast.py."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadreg.device import init_warp, resolve_device
from roadreg.synth.mesh import MeshArrays

MAX_T = 1.0e4


@dataclass(frozen=True)
class Hits:
    """First hits of N rays; entries of rays that hit nothing are NaN / -1."""

    t: np.ndarray  # (N,) float64 distance along the unit ray, NaN: miss
    face: np.ndarray  # (N,) int64, -1: miss
    point: np.ndarray  # (N, 3) float64 scene-local
    normal: np.ndarray  # (N, 3) unit shading normal, facing the ray's origin

    @property
    def hit(self) -> np.ndarray:
        return self.face >= 0


class MeshCaster:
    """Uploads a scene mesh once and casts batches of rays against it."""

    def __init__(self, mesh: MeshArrays, device: str | None = "cpu"):
        self.wp = init_warp()
        self.device = resolve_device(device)
        self.mesh = mesh
        wp = self.wp
        self._points = wp.array(mesh.vertices.astype(np.float32), dtype=wp.vec3, device=self.device)
        self._indices = wp.array(mesh.faces.astype(np.int32).ravel(), dtype=wp.int32, device=self.device)
        self._wp_mesh = wp.Mesh(points=self._points, indices=self._indices)

    def _query(self, origins: np.ndarray, dirs: np.ndarray, max_t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from roadreg.kernels.raycast import first_hit

        wp = self.wp
        n = origins.shape[0]
        t = wp.empty(n, dtype=float, device=self.device)
        face = wp.empty(n, dtype=wp.int32, device=self.device)
        bary = wp.empty(n, dtype=wp.vec2, device=self.device)
        wp.launch(kernel=first_hit, dim=n,
                  inputs=[self._wp_mesh.id, wp.array(origins.astype(np.float32), dtype=wp.vec3, device=self.device),
                          wp.array(dirs.astype(np.float32), dtype=wp.vec3, device=self.device), float(max_t)],
                  outputs=[t, face, bary], device=self.device)
        return t.numpy().astype(np.float64), face.numpy().astype(np.int64), bary.numpy().astype(np.float64)

    def cast(self, origins: np.ndarray, dirs: np.ndarray, max_t: float = MAX_T) -> Hits:
        """First hits of rays origins (N, 3) + t dirs (N, 3) (unit), scene-local."""
        origins = np.broadcast_to(np.asarray(origins, np.float64), dirs.shape)
        t, face, bary = self._query(origins, dirs, max_t)
        hit = face >= 0
        tri = self.mesh.faces[face[hit]]
        u, v = bary[hit, 0:1], bary[hit, 1:2]
        w = 1.0 - u - v
        point = np.full(dirs.shape, np.nan)
        # The hit point from the float64 vertices (barycentrics are float32-exact enough at < 1e-4 m).
        point[hit] = u * self.mesh.vertices[tri[:, 0]] + v * self.mesh.vertices[tri[:, 1]] + w * self.mesh.vertices[tri[:, 2]]
        normal = np.full(dirs.shape, np.nan)
        n = u * self.mesh.normals[tri[:, 0]] + v * self.mesh.normals[tri[:, 1]] + w * self.mesh.normals[tri[:, 2]]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        facing = np.einsum("ij,ij->i", n, dirs[hit]) > 0
        n[facing] *= -1.0
        normal[hit] = n
        t = np.where(hit, t, np.nan)
        return Hits(t=t, face=np.where(hit, face, -1), point=point, normal=normal)

    def visible(self, points: np.ndarray, normals: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(N,) bool: nothing blocks points (N, 3) towards the unit `direction` (the sun)."""
        d = np.broadcast_to(np.asarray(direction, np.float64), points.shape)
        origins = points + 0.01 * normals + 0.002 * d
        _, face, _ = self._query(origins, np.ascontiguousarray(d), MAX_T)
        return face < 0
