"""Daylight: a sun (direct light with shadows) and a sky (ambient), for the photo and the survey colours."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Daylight:
    sun_dir: tuple[float, float, float]  # unit vector towards the sun, scene frame (z up)
    sun_rgb: tuple[float, float, float]  # direct irradiance per channel
    sky_rgb: tuple[float, float, float]  # ambient irradiance per channel from the upper hemisphere

    @staticmethod
    def random(rng: np.random.Generator, elevation_deg: tuple[float, float], overcast_p: float = 0.0) -> Daylight:
        """A sun at a random azimuth and elevation in the range; warmer when low, sometimes overcast."""
        el = np.radians(rng.uniform(*elevation_deg))
        az = rng.uniform(0.0, 2 * np.pi)
        sun = (float(np.cos(el) * np.cos(az)), float(np.cos(el) * np.sin(az)), float(np.sin(el)))
        warmth = 1.0 - np.sin(el)  # 0 at zenith, 1 at the horizon
        sun_rgb = np.array([1.0, 0.93 - 0.12 * warmth, 0.85 - 0.3 * warmth]) * 3.0
        sky_rgb = np.array([0.55, 0.62, 0.75])
        if rng.uniform() < overcast_p:
            sun_rgb, sky_rgb = sun_rgb * 0.15, np.array([0.95, 0.97, 1.0])
        return Daylight(sun, tuple(float(v) for v in sun_rgb), tuple(float(v) for v in sky_rgb))

    def irradiance(self, normal: np.ndarray, sunlit: np.ndarray) -> np.ndarray:
        """(N, 3) light arriving at surfaces with unit normals (N, 3); sunlit (N,) from shadow rays."""
        cos_sun = np.clip(normal @ np.asarray(self.sun_dir), 0.0, None) * sunlit
        sky_view = 0.5 + 0.5 * normal[:, 2]  # the fraction of the sky a tilted surface sees
        return cos_sun[:, None] * np.asarray(self.sun_rgb) + sky_view[:, None] * np.asarray(self.sky_rgb)


def sky_colour(dirs: np.ndarray, daylight: Daylight) -> np.ndarray:
    """(N, 3) radiance of the sky along unit view directions: brighter at the horizon and near the sun."""
    up = np.clip(dirs[:, 2], 0.0, 1.0)
    base = np.outer(1.0 - up, [0.95, 0.95, 1.0]) + np.outer(up, [0.45, 0.6, 0.95])
    glow = np.clip(dirs @ np.asarray(daylight.sun_dir), 0.0, 1.0) ** 16
    return (base * np.asarray(daylight.sky_rgb) / 0.7 + glow[:, None] * 2.0) * 0.9
