"""Albedo and LiDAR reflectance at ray hits, from each face's material and texture frame."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadreg.synth.ground import GroundMap
from roadreg.synth.mesh import CONE, FACADE, FOLIAGE, GLASS, GROUND, PLAIN, MeshArrays
from roadreg.synth.noise import fbm, value_noise

WINDOW_GLASS = np.array([0.035, 0.045, 0.055])
WINDOW_FRAME = np.array([0.55, 0.55, 0.52])


@dataclass(frozen=True)
class Surface:
    albedo: np.ndarray  # (N, 3) linear
    reflectance: np.ndarray  # (N,) in [0, 1]
    glossy: np.ndarray  # (N,) bool: glass, which mirrors the sky in the photo


def surface_at(mesh: MeshArrays, ground: GroundMap, face: np.ndarray, point: np.ndarray, seed: int) -> Surface:
    """Albedo, reflectance and gloss of hits on faces (N,) at scene-local points (N, 3)."""
    n = face.shape[0]
    albedo = np.zeros((n, 3))
    refl = np.zeros(n)
    glossy = np.zeros(n, bool)
    mat_index = mesh.face_material[face]
    frame = mesh.face_frame[face]
    rel = point - frame[:, 0]
    uv = np.stack([np.einsum("ij,ij->i", rel, frame[:, 1]), np.einsum("ij,ij->i", rel, frame[:, 2])], 1)
    for k, mat in enumerate(mesh.materials):
        sel = np.flatnonzero(mat_index == k)
        if sel.size == 0:
            continue
        p = point[sel]
        base = np.asarray(mat.rgb, np.float64)
        if mat.kind == GROUND:
            a, r = ground.sample(p[:, :2])
            albedo[sel], refl[sel] = a, r
        elif mat.kind == FACADE:
            a, r, g = _facade(uv[sel], base, mat.reflectance, mat.param, p, seed)
            albedo[sel], refl[sel], glossy[sel] = a, r, g
        elif mat.kind == FOLIAGE:
            shade = 0.55 + 0.45 * fbm(p, 0.6, seed + 11, octaves=3)
            albedo[sel] = base * shade[:, None] * (1 + 0.25 * value_noise(p, 0.15, seed + 12))[:, None]
            refl[sel] = mat.reflectance * (0.7 + 0.3 * shade)
        elif mat.kind == GLASS:
            albedo[sel] = base
            refl[sel] = mat.reflectance
            glossy[sel] = True
        elif mat.kind in (PLAIN, CONE):
            grain = 1.0 + 0.08 * fbm(p, 0.5, seed + 13, octaves=2)
            albedo[sel] = base * grain[:, None]
            refl[sel] = mat.reflectance * grain
        else:
            raise ValueError(f"unknown material kind {mat.kind}")
    return Surface(np.clip(albedo, 0.0, 1.0), np.clip(refl, 0.0, 1.0), glossy)


def _facade(uv: np.ndarray, base: np.ndarray, reflectance: float, param, p: np.ndarray, seed: int):
    """A wall with a grid of framed windows; uv = (along the wall, height above its base)."""
    pitch_u, pitch_v, win_u, win_v = param
    cu = np.mod(uv[:, 0], pitch_u) - 0.5 * pitch_u
    cv = np.mod(uv[:, 1], pitch_v) - 0.5 * pitch_v
    floor = uv[:, 1] > 0.6 * pitch_v  # no windows at street level below 0.6 storeys
    frame_w = 0.08
    in_frame = floor & (np.abs(cu) < 0.5 * win_u + frame_w) & (np.abs(cv) < 0.5 * win_v + frame_w)
    in_glass = floor & (np.abs(cu) < 0.5 * win_u) & (np.abs(cv) < 0.5 * win_v)
    wall = base * (1.0 + 0.1 * fbm(p, 0.8, seed + 21, octaves=2))[:, None]
    albedo = np.where(in_frame[:, None], WINDOW_FRAME, wall)
    albedo = np.where(in_glass[:, None], WINDOW_GLASS, albedo)
    refl = np.where(in_glass, 0.05, np.where(in_frame, 0.5, reflectance))
    return albedo, refl, in_glass
