"""The camera simulator: ray-casts the analytic scene (not the point cloud) and applies a camera's effects."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from roadreg.camera import Camera
from roadreg.synth.ground import GroundMap
from roadreg.synth.light import Daylight, sky_colour
from roadreg.synth.materials import surface_at
from roadreg.synth.raycast import MeshCaster


@dataclass(frozen=True)
class CameraEffects:
    """What makes the photo differ from a clean rendering; `random` draws a plausible set."""

    exposure_ev: float = 0.0  # relative to auto-exposure
    gamma: float = 2.2
    blur_sigma_px: float = 0.7  # optics and demosaicing
    vignetting: float = 0.3  # relative fall-off at the image corners
    read_noise: float = 0.004  # linear units
    shot_noise: float = 0.01  # sqrt-signal scale
    jpeg_quality: int = 85  # 0 disables JPEG round-trip
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @staticmethod
    def random(rng: np.random.Generator) -> CameraEffects:
        return CameraEffects(
            exposure_ev=float(rng.uniform(-0.4, 0.4)), gamma=float(rng.uniform(1.9, 2.5)),
            blur_sigma_px=float(rng.uniform(0.5, 1.1)), vignetting=float(rng.uniform(0.15, 0.45)),
            read_noise=float(rng.uniform(0.002, 0.008)), shot_noise=float(rng.uniform(0.005, 0.02)),
            jpeg_quality=int(rng.integers(60, 92)),
            white_balance=tuple(float(v) for v in rng.uniform([0.9, 1.0, 0.85], [1.1, 1.0, 1.15])),
        )


def photo_radiance(caster: MeshCaster, ground: GroundMap, camera: Camera, R_world_from_cam: np.ndarray,
                   centre: np.ndarray, daylight: Daylight, seed: int) -> np.ndarray:
    """(H, W, 3) linear RGB radiance through each pixel centre (the camera's distortion included).

    R_world_from_cam, centre: the camera's orientation and position in the scene-local frame.
    """
    dirs = (camera.ray_map().reshape(-1, 3).astype(np.float64)) @ R_world_from_cam.T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    hits = caster.cast(centre, dirs)
    radiance = sky_colour(dirs, daylight)
    h = hits.hit
    surf = surface_at(caster.mesh, ground, hits.face[h], hits.point[h], seed)
    sunlit = caster.visible(hits.point[h], hits.normal[h], np.asarray(daylight.sun_dir))
    lit = surf.albedo * daylight.irradiance(hits.normal[h], sunlit.astype(np.float64))
    if surf.glossy.any():  # glass mirrors the sky: Fresnel-like, stronger at grazing angles
        d = dirs[h][surf.glossy]
        nrm = hits.normal[h][surf.glossy]
        cos_i = np.abs(np.einsum("ij,ij->i", d, nrm))
        mirror = d - 2 * np.einsum("ij,ij->i", d, nrm)[:, None] * nrm
        fresnel = 0.04 + 0.96 * (1 - cos_i) ** 5
        lit[surf.glossy] += 0.6 * fresnel[:, None] * sky_colour(mirror, daylight)
    radiance[h] = lit
    return radiance.reshape(camera.height, camera.width, 3)


def develop(radiance: np.ndarray, effects: CameraEffects, rng: np.random.Generator) -> np.ndarray:
    """Linear radiance -> (H, W, 3) uint8 BGR photo: blur, vignetting, exposure, noise, gamma, JPEG."""
    h, w, _ = radiance.shape
    img = cv2.GaussianBlur(radiance.astype(np.float32), (0, 0), effects.blur_sigma_px)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - 0.5 * (w - 1)) ** 2 + (yy - 0.5 * (h - 1)) ** 2) / (0.25 * (w * w + h * h))
    img *= (1.0 - effects.vignetting * r2)[..., None]
    luma = img @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    img *= 0.18 / max(float(np.median(luma)), 1e-6) * 2.0 ** effects.exposure_ev  # auto-exposure to mid-gray
    img *= np.asarray(effects.white_balance, np.float32)
    noise = rng.standard_normal(img.shape).astype(np.float32)
    img = img + noise * np.sqrt(effects.read_noise**2 + effects.shot_noise**2 * np.clip(img, 0, None))
    img = np.clip(img, 0.0, None)
    img = img * (1.0 + img / 4.0) / (1.0 + img)  # a highlight shoulder (Reinhard, white at 2) instead of clipping
    img = np.clip(img, 0.0, 1.0) ** (1.0 / effects.gamma)
    bgr = np.round(255.0 * img[..., ::-1]).astype(np.uint8)
    if effects.jpeg_quality > 0:
        _, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, effects.jpeg_quality])
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return bgr
