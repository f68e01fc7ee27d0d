"""One synthetic scene: plan, meshes for survey time and photo time, camera, cones, cloud and photo."""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.errors import InputError
from roadreg.pose import Pose, compose
from roadreg.synth.layout import Layout
from roadreg.synth.light import Daylight
from roadreg.synth.mesh import GROUND, TriMesh
from roadreg.synth.objects import (
    add_block,
    add_building,
    add_camera_pole,
    add_car,
    add_ground,
    add_pole,
    add_traffic_cone,
    add_tree,
)
from roadreg.synth.photo import CameraEffects, develop, photo_radiance
from roadreg.synth.presets import plan_scene
from roadreg.synth.raycast import MeshCaster
from roadreg.synth.survey import SurveyOptions, survey_cloud

log = logging.getLogger(__name__)
MAX_SIZE = (3840, 2160)


@dataclass(frozen=True)
class SynthOptions:
    width: int = 1280  # photo size (px), up to 3840 x 2160
    height: int = 720
    points: int = 1_000_000  # survey points
    half_extent: float = 50.0  # the surveyed square is |x|, |y| <= this (m)
    ground_res: float = 0.04  # ground texture raster (m per texel)
    cones: int = 6  # traffic cones placed in the photo (ground-truth points)
    distortion: bool = True  # draw lens distortion coefficients for camera.json
    device: str = "cpu"  # Warp device for the ray casts

    def __post_init__(self) -> None:
        if not (16 <= self.width <= MAX_SIZE[0] and 16 <= self.height <= MAX_SIZE[1]):
            raise InputError(f"photo size must be within 16x16..{MAX_SIZE[0]}x{MAX_SIZE[1]}, got {self.width}x{self.height}")
        if not 10.0 <= self.half_extent <= 500.0:
            raise InputError(f"half extent must be in [10, 500] m, got {self.half_extent}")
        if not 0.005 <= self.ground_res <= 0.5:
            raise InputError(f"ground texture resolution must be in [0.005, 0.5] m, got {self.ground_res}")
        if self.cones < 0:
            raise InputError(f"cone count must be >= 0, got {self.cones}")


@dataclass(frozen=True)
class SynthScene:
    preset: str
    seed: int
    camera: Camera
    pose: Pose  # T_cam_from_world, exact
    cloud: PointCloud  # world frame (UTM-sized origin)
    image_bgr: np.ndarray  # (H, W, 3) uint8
    cones_world: np.ndarray  # (K, 3) float64 base centres of the traffic cones
    cones_px: np.ndarray  # (K, 2) their pixels through pose and camera
    rough_position_world: np.ndarray  # (3,) the true centre + up to 2 m / 0.5 m offsets
    origin_world: np.ndarray  # (3,) world coordinates of the scene-local origin
    survey_light: Daylight
    photo_light: Daylight


def _mesh(layout: Layout, half: float, cars) -> TriMesh:
    mesh = TriMesh()
    add_ground(mesh, half + 20.0)
    for b in layout.blocks:
        add_block(mesh, b)
    for b in layout.buildings:
        add_building(mesh, b)
    for t in layout.trees:
        add_tree(mesh, t)
    for p in layout.poles:
        add_pole(mesh, p)
    for c in cars:
        add_car(mesh, c)
    return mesh


def _random_camera(rng: np.random.Generator, opts: SynthOptions) -> Camera:
    w, h = opts.width, opts.height
    hfov = np.radians(rng.uniform(55.0, 85.0))
    fx = 0.5 * w / np.tan(0.5 * hfov)
    K = [[fx, 0.0, 0.5 * (w - 1) + rng.uniform(-0.01, 0.01) * w],
         [0.0, fx * rng.uniform(0.998, 1.002), 0.5 * (h - 1) + rng.uniform(-0.01, 0.01) * h], [0.0, 0.0, 1.0]]
    dist = []
    if opts.distortion:
        dist = [rng.uniform(-0.2, 0.05), rng.uniform(-0.02, 0.05), rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), 0.0]
    return Camera(w, h, K, dist)


def _place_camera(rng, layout: Layout, caster: MeshCaster, camera: Camera) -> Pose:
    """A pole-mounted view (4-12 m up, 5-30 deg down, roll within 1 deg) that sees the scene, not a wall."""
    probe = camera.scaled(64.0 / camera.width)
    for _ in range(80):
        mount, target = layout.mounts[int(rng.integers(len(layout.mounts)))]
        height = rng.uniform(4.0, 12.0)
        to_target = target - mount
        distance = float(np.clip(np.linalg.norm(to_target), 12.0, 45.0))
        yaw = np.degrees(np.arctan2(to_target[1], to_target[0])) + rng.uniform(-20.0, 20.0)
        pitch = float(np.clip(np.degrees(np.arctan2(height, distance)) + rng.uniform(-4, 4), 5.0, 30.0))
        centre = np.array([mount[0], mount[1], height])
        pose = Pose.from_heading(centre, yaw, pitch, rng.uniform(-1.0, 1.0))
        dirs = probe.ray_map().reshape(-1, 3).astype(np.float64) @ pose.R
        hits = caster.cast(centre, dirs)
        t = np.where(hits.hit, hits.t, np.inf)
        # most of the view on the scene, nothing right at the lens, little of it blocked up close
        if hits.hit.mean() > 0.5 and t.min() > 2.5 and np.mean(t < 10.0) < 0.12 and np.median(t) > 8.0:
            return pose
    raise InputError(f"could not place a camera with a clear view in this scene ({len(layout.mounts)} mounts tried)")


CLEAR_PX = 8  # cones keep this far (image) from the silhouette of anything nearer


def _place_cones(rng, caster: MeshCaster, survey: MeshCaster, camera: Camera, pose: Pose, cars, count: int) -> np.ndarray:
    """Base centres (K, 3) on open ground 6-40 m from the camera, 3 m apart, clear of cars, whose base the
    camera sees both in the photo scene (caster) and in the survey scene (survey): a survey-only car on or
    in front of a cone would make the cloud show the car where the photo shows the cone's ground."""
    if count == 0:
        return np.zeros((0, 3))
    uv = np.stack([rng.uniform(0.08, 0.92, 400) * camera.width, rng.uniform(0.35, 0.95, 400) * camera.height], 1)
    dirs = camera.unproject(uv) @ pose.R
    hits = caster.cast(pose.centre_world, dirs)
    in_survey = survey.cast(pose.centre_world, dirs)
    ground_mat = [k for k, m in enumerate(caster.mesh.materials) if m.kind == GROUND]
    usable = hits.hit & (np.nan_to_num(hits.t) >= 6.0) & (np.nan_to_num(hits.t) <= 40.0)
    usable &= (np.nan_to_num(hits.normal[:, 2]) > 0.999) & np.isin(caster.mesh.face_material[hits.face], ground_mat)
    usable &= in_survey.hit & (np.abs(np.nan_to_num(in_survey.t, nan=np.inf) - np.nan_to_num(hits.t)) < 0.05)
    # and nothing nearer within CLEAR_PX of the base in the image, in either scene: a renderer's window that
    # reaches an object's silhouette shows the object, so a cone there would be located on it
    for du, dv in ((CLEAR_PX, 0), (-CLEAR_PX, 0), (0, CLEAR_PX), (0, -CLEAR_PX)):
        around = camera.unproject(uv + [du, dv]) @ pose.R
        for scene in (caster, survey):
            t_near = np.nan_to_num(scene.cast(pose.centre_world, around).t, nan=np.inf)
            usable &= t_near > np.nan_to_num(hits.t) - 1.0
    # the whole cone must be in view: nothing between the camera and its tip or its middle
    for lift in (0.35, 0.7):
        to_tip = hits.point + [0.0, 0.0, lift] - pose.centre_world
        dist = np.linalg.norm(to_tip, axis=1)
        seen = caster.cast(pose.centre_world, to_tip / dist[:, None])
        usable &= ~(np.nan_to_num(seen.t, nan=np.inf) < dist - 0.3)
    chosen: list[np.ndarray] = []
    for i in np.flatnonzero(usable):
        p = hits.point[i]
        if any(np.linalg.norm(p[:2] - np.asarray(c.xy)) < 0.5 * c.length + 0.6 for c in cars):
            continue
        if all(np.linalg.norm(p[:2] - q[:2]) > 3.0 for q in chosen):
            chosen.append(p)
        if len(chosen) == count:
            break
    return np.array(chosen).reshape(-1, 3)


def generate_scene(preset: str, seed: int, options: SynthOptions | None = None) -> SynthScene:
    """A scene of `preset` drawn from `seed` (deterministic): survey cloud, photo and exact ground truth."""
    t0 = time.perf_counter()
    opts = options or SynthOptions()
    layout = plan_scene(preset, seed, opts.half_extent, opts.ground_res)
    rng = np.random.default_rng([seed, 7])
    in_survey = rng.uniform(size=len(layout.parking)) < 0.9
    in_photo = rng.uniform(size=len(layout.parking)) < 0.9  # parked cars moved, added or gone
    traffic_survey = rng.uniform(size=len(layout.traffic)) < 0.5
    survey_cars = [c for c, s in zip(layout.parking, in_survey) if s] + \
                  [c for c, s in zip(layout.traffic, traffic_survey) if s]
    photo_cars = [c for c, s in zip(layout.parking, in_photo) if s] + \
                 [c for c, s in zip(layout.traffic, traffic_survey) if not s]
    ground = layout.painter.map
    camera = _random_camera(rng, opts)
    photo_mesh = _mesh(layout, opts.half_extent, photo_cars)
    base_photo = MeshCaster(photo_mesh.arrays(), opts.device)
    pose_local = _place_camera(rng, layout, base_photo, camera)
    centre = pose_local.centre_world
    forward = pose_local.R[2, :2]
    survey_mesh = _mesh(layout, opts.half_extent, survey_cars)
    add_camera_pole(survey_mesh, centre, forward)
    survey_caster = MeshCaster(survey_mesh.arrays(), opts.device)
    cones = _place_cones(rng, base_photo, survey_caster, camera, pose_local, photo_cars + survey_cars, opts.cones)
    add_camera_pole(photo_mesh, centre, forward)
    for c in cones:
        add_traffic_cone(photo_mesh, c)
    photo_caster = MeshCaster(photo_mesh.arrays(), opts.device)
    survey_light = Daylight.random(rng, (55.0, 75.0))
    photo_light = Daylight.random(rng, (15.0, 60.0), overcast_p=0.2)
    survey_opts = SurveyOptions(points=opts.points, half_extent=opts.half_extent,
                                range_noise_m=float(rng.uniform(0.01, 0.03)))
    t1 = time.perf_counter()
    pts = survey_cloud(survey_caster, ground, survey_light, survey_opts, rng, seed)
    t2 = time.perf_counter()
    radiance = photo_radiance(photo_caster, ground, camera, pose_local.R.T, centre, photo_light, seed)
    image = develop(radiance, CameraEffects.random(rng), rng)
    t3 = time.perf_counter()
    log.info("synth %s seed %d: plan+place %.1f s, survey %.1f s (%d points), photo %.1f s",
             preset, seed, t1 - t0, t2 - t1, len(pts.xyz), t3 - t2)

    origin = np.array([440000.0 + 1000.0 * (seed % 97), 4420000.0 + 1000.0 * (seed % 89), 30.0 + seed % 50])
    T_local_from_world = np.eye(4)
    T_local_from_world[:3, 3] = -origin
    pose = Pose(compose(pose_local.T_cam_from_world, T_local_from_world))
    cloud = PointCloud(origin, pts.xyz.astype(np.float32), rgb=pts.rgb, intensity=pts.intensity,
                       source=f"synth:{preset}:{seed}")
    cones_world = cones + origin
    cones_px = camera.project((pose.R @ cones_world.T).T + pose.t)[0] if len(cones) else np.zeros((0, 2))
    offset = np.concatenate([rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.5, 0.5, 1)])
    return SynthScene(preset, seed, camera, pose, cloud, image, cones_world, cones_px,
                      pose.centre_world + offset, origin, survey_light, photo_light)
