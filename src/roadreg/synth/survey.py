"""The prior point cloud as a survey drone's LiDAR would capture it: parallel strips, first returns."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roadreg.errors import InputError
from roadreg.synth.ground import GroundMap
from roadreg.synth.light import Daylight
from roadreg.synth.materials import surface_at
from roadreg.synth.raycast import MeshCaster


@dataclass(frozen=True)
class SurveyOptions:
    points: int = 1_000_000  # points kept inside the surveyed square
    half_extent: float = 50.0  # the surveyed square is |x|, |y| <= this (m, scene frame)
    altitude: float = 60.0  # flight height above the ground (m)
    strip_spacing: float = 20.0  # distance between parallel flight lines (m)
    scan_half_angle_deg: float = 35.0  # across-track scan range; oblique rays reach the walls
    range_noise_m: float = 0.02  # 1-sigma range noise along each ray

    def __post_init__(self) -> None:
        if self.points < 1:
            raise InputError(f"survey needs at least one point, got {self.points}")
        if not 0.0 <= self.range_noise_m <= 0.5:
            raise InputError(f"range noise must be in [0, 0.5] m, got {self.range_noise_m}")


@dataclass(frozen=True)
class SurveyPoints:
    xyz: np.ndarray  # (N, 3) float64 scene-local
    rgb: np.ndarray  # (N, 3) uint8, survey-time colours
    intensity: np.ndarray  # (N,) float32 in [0, 65535], from reflectance and incidence


def _rays(rng: np.random.Generator, n: int, opts: SurveyOptions) -> tuple[np.ndarray, np.ndarray]:
    """Pulses from a criss-cross flight plan: strips along x and along y, scanning across track."""
    half = opts.half_extent
    strips = np.arange(-half, half + 1e-9, opts.strip_spacing)
    offset = strips[rng.integers(0, strips.size, n)]
    along_pos = rng.uniform(-half - 10.0, half + 10.0, n)
    across = np.radians(rng.uniform(-opts.scan_half_angle_deg, opts.scan_half_angle_deg, n))
    along = np.radians(rng.uniform(-10.0, 10.0, n))
    d = np.stack([np.sin(along), np.sin(across) * np.cos(along), -np.cos(across) * np.cos(along)], 1)
    origins = np.stack([along_pos, offset, np.full(n, opts.altitude)], 1)
    swap = rng.uniform(size=n) < 0.5  # the second pass flies along y
    origins[swap, :2] = origins[swap][:, [1, 0]]
    d[swap, :2] = d[swap][:, [1, 0]]
    return origins, d / np.linalg.norm(d, axis=1, keepdims=True)


def survey_cloud(caster: MeshCaster, ground: GroundMap, daylight: Daylight, opts: SurveyOptions,
                 rng: np.random.Generator, seed: int) -> SurveyPoints:
    """First returns of a drone survey, coloured by the scene's textures under `daylight`."""
    parts = []
    kept = 0
    while kept < opts.points:
        n = int((opts.points - kept) * 1.1) + 1000
        origins, dirs = _rays(rng, n, opts)
        hits = caster.cast(origins, dirs)
        inside = hits.hit & np.all(np.abs(hits.point[:, :2]) <= opts.half_extent, axis=1)
        idx = np.flatnonzero(inside)[: opts.points - kept]
        parts.append((hits.point[idx], hits.normal[idx], hits.face[idx], dirs[idx]))
        kept += idx.size
    point, normal, face, dirs = (np.concatenate([p[k] for p in parts]) for k in range(4))
    surf = surface_at(caster.mesh, ground, face, point, seed)
    sunlit = caster.visible(point, normal, np.asarray(daylight.sun_dir)).astype(np.float64)
    radiance = surf.albedo * daylight.irradiance(normal, sunlit)
    # the survey camera exposes so that sunlit white paint on flat ground just does not clip
    luma = np.array([0.2126, 0.7152, 0.0722])
    white = 0.85 * float(daylight.irradiance(np.array([[0.0, 0.0, 1.0]]), np.ones(1))[0] @ luma)
    exposure = 0.9 / white
    rgb = np.round(255.0 * np.clip(radiance * exposure, 0.0, 1.0) ** (1 / 2.2)).astype(np.uint8)
    cos_inc = np.abs(np.einsum("ij,ij->i", normal, dirs))
    intensity = surf.reflectance * (0.3 + 0.7 * cos_inc) * (1.0 + 0.05 * rng.standard_normal(face.size))
    xyz = point + dirs * (opts.range_noise_m * rng.standard_normal(face.size))[:, None]
    return SurveyPoints(xyz, rgb, np.clip(np.round(intensity * 60000.0), 0, 65535).astype(np.float32))
