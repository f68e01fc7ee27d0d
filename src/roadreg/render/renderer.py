"""Neighbor rendering of a point cloud from a camera pose, with the 3D point behind every pixel.

`Renderer(cloud)` uploads the cloud once; `render(camera, pose)` runs the Warp
kernels of roadreg.kernels (z-buffer, window minimum, neighbor shading) and
returns host maps; `render_many` re-renders many poses without re-uploading.
One renderer may be used from several threads at once (each thread renders into its
own device images). On Warp's CPU device, which runs a kernel on one thread, the
per-pixel kernels run in row bands and the z-buffer in ranges of points on every core
(`Renderer(cpu_threads=...)`).
"""
from __future__ import annotations

import logging
import os
import threading
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, Iterator

import numpy as np

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.device import init_warp, resolve_device
from roadreg.errors import InputError
from roadreg.kernels.neighbor import (
    MAX_RADIUS, PixelMaps, ShadeParams, ZImage, adaptive_radius, direct_render, front_rows, neighbor_render,
    neighbor_render_adaptive, occupied_runs, window_min_cols, window_min_rows,
)
from roadreg.kernels.neighbor_tiled import BLOCK_THREADS, BLOCK_X, BLOCK_Y, TILE_RADIUS, TILED_KERNELS
from roadreg.kernels.zbuffer import (
    MORTON_BITS, MORTON_CELLS, gather_points, merge_keys, morton_codes, resolve_zbuffer, set_point_values,
    zbuffer_points,
)
from roadreg.pose import Pose
from roadreg.render.params import camera_params, to_warp_struct
from roadreg.render.values import point_values, resolve_appearance

log = logging.getLogger(__name__)

SIMT_BLOCK = 128  # neighbor kernels: 15 % faster than 256 on an H100 (benchmarks/profile_render.py)
SHADE_MODES = {"rgb": 0, "intensity": 0, "headlight": 1, "sky": 2, "depth": 3}
RENDER_MODES = ("neighbor", "direct")
WEIGHTS = ("paper", "image")
FOREGROUNDS = ("plane", "depth")
# Warp runs a CPU kernel on one thread; the neighbour kernels run in this many row bands per thread so that
# the bands (sky rows are cheap, ground rows dear) keep every thread busy
BANDS_PER_THREAD = 4
# the CPU's z-buffer projects its points in at most this many ranges at once, each into its own key image (a 4K
# image's keys take 66 MB), since the projection is bound by memory more than by cores
ZBUFFER_RANGES = 4


@lru_cache(maxsize=None)
def _band_pool(pid: int, threads: int) -> ThreadPoolExecutor:
    """The band threads of this process (keyed by pid: a forked child does not inherit its parent's threads)."""
    return ThreadPoolExecutor(max_workers=threads, thread_name_prefix="roadreg-render")


@dataclass(frozen=True)
class RenderOptions:
    mode: str = "neighbor"  # "neighbor" (the seed method) or "direct" (plain z-buffer projection)
    radius: int | None = None  # neighbour window half-size r in px; None adapts it per pixel to the local density
    # foreground: "plane" keeps the window points within xi (m) of the plane through those within xi + xi_rel d
    # of the nearest depth d (kernels.neighbor.foreground); "depth", the paper's, keeps those within xi of d.
    # On oblique ground the paper's shifts texture towards the camera by about the radius: the refinement
    # followed it, 0.26 deg / 0.10 m off the truth on plaza 2 against 0.015 deg / 0.008 m (benchmarks/RESULTS.md)
    foreground: str = "plane"
    xi: float = 0.3
    xi_rel: float = 0.01
    appearance: str = "auto"  # rgb | intensity | headlight | sky | depth; auto: rgb, else intensity, else headlight
    scale: float = 1.0  # render at this fraction of the camera's resolution (sparse sweeps match better at ~0.25)
    near: float = 0.1  # ignore points closer than this (m)
    far: float = 2000.0  # ignore points farther than this (m)
    min_radius: int = 1  # the adaptive radius is at least this
    max_radius: int = 4  # and at most this (also the window that measures the local density)
    target_neighbours: float = 4.0  # the adaptive radius aims at this many front-layer points per window
    depth_ref: float = 5.0  # depth shading: gray = min(1, depth_ref / depth)
    up_world: tuple[float, float, float] = (0.0, 0.0, 1.0)  # light direction of the "sky" shading
    # shading weights: "paper" (W = (xi + d_min - d) exp(-D), D in m) or "image" (W = exp(-D_px / idw_px),
    # D in pixels at the hit's depth), which keeps texture edges where they are on oblique surfaces
    weights: str = "image"
    idw_px: float = 0.5

    def __post_init__(self) -> None:
        if self.mode not in RENDER_MODES:
            raise InputError(f"unknown render mode {self.mode!r}; expected one of {', '.join(RENDER_MODES)}")
        if self.radius is not None and not 0 <= int(self.radius) <= MAX_RADIUS:
            raise InputError(f"neighbour radius must be 0..{MAX_RADIUS} px, got {self.radius}")
        if not 1 <= self.min_radius <= self.max_radius <= MAX_RADIUS:
            raise InputError(f"need 1 <= min_radius <= max_radius <= {MAX_RADIUS}, got {self.min_radius}, {self.max_radius}")
        if not self.xi > 0:
            raise InputError(f"foreground threshold xi must be positive, got {self.xi}")
        if self.foreground not in FOREGROUNDS:
            raise InputError(f"unknown foreground {self.foreground!r}; expected one of {', '.join(FOREGROUNDS)}")
        if not 0.0 <= self.xi_rel <= 1.0:
            raise InputError(f"relative foreground threshold xi_rel must be in [0, 1], got {self.xi_rel}")
        if not 0 < self.near < self.far <= 400_000.0:  # depth in 0.1 mm units must fit the key's 32 bits
            raise InputError(f"need 0 < near < far <= 400000 m, got near {self.near}, far {self.far}")
        if self.weights not in WEIGHTS:
            raise InputError(f"unknown shading weights {self.weights!r}; expected one of {', '.join(WEIGHTS)}")
        if not self.idw_px > 0:
            raise InputError(f"idw_px must be positive, got {self.idw_px}")
        if not 0 < self.scale <= 4:
            raise InputError(f"render scale must be in (0, 4], got {self.scale}")


@dataclass
class RenderResult:
    """Maps of one view; empty pixels are 0 (gray), NaN (the other float maps), -1 (index) and False (valid).

    camera: the camera rendered (scaled when options.scale != 1).
    gray: (H, W) float32 in [0, 1]; depth: (H, W) float32 camera z (m);
    xyz_world: (H, W, 3) float64 world point seen through each pixel;
    normal_cam: (H, W, 3) float32 surface normal in the camera frame, facing the camera; where the window's points
    define no plane, the reversed pixel ray (roadreg.edges.lift.fitted_normals tells them apart);
    source_index: (H, W) int64 index of the cloud point nearest to the pixel's 3D point;
    valid: (H, W) bool; radius: the neighbour radius used (-1: adaptive per pixel; 0: direct).
    """

    camera: Camera
    pose: Pose
    gray: np.ndarray
    depth: np.ndarray
    xyz_world: np.ndarray
    normal_cam: np.ndarray
    source_index: np.ndarray
    valid: np.ndarray
    radius: int

    def as_npz_dict(self) -> dict[str, np.ndarray]:
        """The arrays `roadreg render --xyz-out` writes."""
        return {"xyz": self.xyz_world, "depth": self.depth, "valid": self.valid, "gray": self.gray,
                "normal": self.normal_cam, "index": self.source_index}

    def gray_uint8(self) -> np.ndarray:
        return np.round(np.nan_to_num(self.gray, nan=0.0) * 255.0).clip(0, 255).astype(np.uint8)


class _Buffers:
    """Device images for one render size, reused across renders."""

    def __init__(self, wp, width: int, height: int, device: str, key_images: int):
        shape = (height, width)
        self.keys = wp.empty(shape, dtype=wp.uint64, device=device)
        # the z-buffers of the other CPU threads' ranges of points (Renderer._zbuffer)
        self.more_keys = [wp.empty(shape, dtype=wp.uint64, device=device) for _ in range(key_images - 1)]
        # The resolved z-buffer carries a zero border so that window reads need no bounds checks;
        # the per-row kernels see the interior view.
        pad = MAX_RADIUS
        self.padded_points = wp.zeros((height + 2 * pad, width + 2 * pad), dtype=wp.vec4, device=device)
        self.pixel_points = self.padded_points[pad:pad + height, pad:pad + width]
        self.image = ZImage()
        self.image.points = self.padded_points
        # only the CPU's window passes read it (kernels.neighbor.ZImage)
        runs_shape = (height + 2 * pad, width + 2 * pad + 1) if device == "cpu" else (1, 1)
        self.image.next_col = wp.empty(runs_shape, dtype=wp.int32, device=device)
        self.pixel_index = wp.empty(shape, dtype=wp.int32, device=device)
        self.rows = wp.empty(shape, dtype=float, device=device)
        self.depth_min = wp.empty(shape, dtype=float, device=device)
        self.gray = wp.empty(shape, dtype=float, device=device)
        self.depth = wp.empty(shape, dtype=float, device=device)
        self.xyz_local = wp.empty(shape, dtype=wp.vec3, device=device)
        self.normal = wp.empty(shape, dtype=wp.vec3, device=device)
        self.source = wp.empty(shape, dtype=wp.int32, device=device)
        self.count = wp.empty(shape, dtype=wp.int32, device=device)
        self.occupancy = wp.empty(shape, dtype=wp.int32, device=device)
        self.radius = wp.empty(shape, dtype=wp.int32, device=device)
        self.maps = PixelMaps()
        self.maps.gray, self.maps.depth, self.maps.xyz_local = self.gray, self.depth, self.xyz_local
        self.maps.normal_cam, self.maps.source, self.maps.count = self.normal, self.source, self.count


class Renderer:
    """Renders one cloud from many cameras and poses on one Warp device."""

    def __init__(self, cloud: PointCloud, device: str | None = "auto", options: RenderOptions = RenderOptions(),
                 cpu_threads: int | None = None):
        """cpu_threads: on Warp's CPU device the neighbour kernels run in row bands on this many threads at
        once (None: every core; 1: one launch)."""
        if len(cloud) == 0:
            raise InputError("cannot render an empty cloud", cloud.source or None)
        self.wp = init_warp()
        self.device = resolve_device(device)
        if cpu_threads is not None and cpu_threads < 1:
            raise InputError(f"cpu_threads must be at least 1, got {cpu_threads}")
        self.cpu_threads = 1 if self.device != "cpu" else (cpu_threads or os.cpu_count() or 1)
        self.cloud = cloud
        self.options = options
        # (x, y, z, value) per point in Morton order (kernels.zbuffer), one array per value appearance ("rgb",
        # "intensity"; "none" while no values were asked for); shaded appearances ignore w and take any.
        # self.order[i]: the cloud index of stored point i.
        xyzw = np.concatenate([cloud.xyz_local, np.zeros((len(cloud), 1), np.float32)], axis=1)
        points, self.order = self._spatially_ordered(self.wp.array(xyzw, dtype=self.wp.vec4, device=self.device))
        self._points = {"none": points}
        self._rays: dict[tuple, tuple] = {}
        # Renders may run in several threads at once (the refinement's two runs): each thread has its own
        # device images; the shared caches are filled under the lock.
        self._lock = threading.Lock()
        self._local = threading.local()
        # Shared-memory tiles pay off on CUDA; Warp's CPU backend runs one thread per block.
        self.use_tiled = self.device.startswith("cuda")

    def _spatially_ordered(self, points):
        """The points sorted by their Morton code, and the cloud index of each."""
        wp, n = self.wp, len(self.cloud)
        lo = self.cloud.xyz_local.min(axis=0)
        extent = float((self.cloud.xyz_local.max(axis=0) - lo).max())
        codes = wp.empty(2 * n, dtype=wp.int32, device=self.device)  # the radix sort's scratch doubles them
        order = wp.empty(2 * n, dtype=wp.int32, device=self.device)
        wp.launch(kernel=morton_codes, dim=n, inputs=[points, wp.vec3(*lo.astype(np.float32)), MORTON_CELLS / max(extent, 1e-6)],
                  outputs=[codes, order], device=self.device)
        wp.utils.radix_sort_pairs(codes, order, n, 0, 3 * MORTON_BITS)
        order = wp.clone(order[:n])
        ordered = wp.empty(n, dtype=wp.vec4, device=self.device)
        wp.launch(kernel=gather_points, dim=n, inputs=[points, order], outputs=[ordered], device=self.device)
        return ordered, order

    # ------------------------------------------------------------------ cache
    @property
    def points(self):
        """The stored points, (N,) Warp vec4 in Morton order: x, y, z in the cloud's local frame, w the values of
        a value appearance (zeros before one was rendered); point i is cloud point self.order[i]."""
        return self._points_for("none")

    def _points_for(self, appearance: str):
        """The points with their w holding the per-point values of `appearance` (any array when it has none)."""
        with self._lock:
            if appearance not in ("rgb", "intensity"):
                return next(iter(self._points.values()))
            if appearance not in self._points:
                values = self.wp.array(point_values(self.cloud, appearance), dtype=float, device=self.device)
                # the first value appearance fills the uploaded array in place (a shaded render reading it
                # meanwhile ignores w); a second one gets a copy, leaving the first one's values alone
                if "none" in self._points:
                    points = self._points.pop("none")
                else:
                    points = self.wp.clone(next(iter(self._points.values())))
                self.wp.launch(kernel=set_point_values, dim=len(self.cloud), inputs=[values, self.order],
                               outputs=[points], device=self.device)
                self._points[appearance] = points
            return self._points[appearance]

    def _camera_arrays(self, camera: Camera, near: float):
        key = (camera.size, camera.K.tobytes(), camera.dist.tobytes(), camera.model, near)
        with self._lock:
            if key not in self._rays:
                params = camera_params(camera, near)
                rays = self.wp.array(camera.ray_map(), dtype=self.wp.vec3, device=self.device)
                self._rays[key] = (to_warp_struct(params), rays)
            return self._rays[key]

    def _buffers_for(self, camera: Camera) -> _Buffers:
        buffers = getattr(self._local, "buffers", None)
        if buffers is None:
            buffers = self._local.buffers = {}
        if camera.size not in buffers:
            buffers[camera.size] = _Buffers(self.wp, camera.width, camera.height, self.device,
                                            min(self.cpu_threads, ZBUFFER_RANGES))
        return buffers[camera.size]

    # ---------------------------------------------------------------- kernels
    def _local_pose(self, pose: Pose) -> tuple:
        R = pose.R
        t_local = R @ self.cloud.origin + pose.t  # X_cam = R (origin + x_local) + t
        wp = self.wp
        return wp.mat33(*R.astype(np.float32).reshape(-1)), wp.vec3(*t_local.astype(np.float32))

    def _window_min(self, buf: _Buffers, radius: int) -> None:
        shape = buf.keys.shape
        self._launch_rows(window_min_rows, shape, [buf.pixel_points, radius, buf.rows])
        self._launch_rows(window_min_cols, shape, [buf.rows, radius, buf.depth_min])

    def _adaptive_radius(self, buf: _Buffers, opts: RenderOptions) -> None:
        """Per-pixel radius map from the local density of the nearest surface in the z-buffer."""
        shape = buf.keys.shape
        self._window_min(buf, int(opts.max_radius))
        self._launch_rows(front_rows, shape,
                          [buf.pixel_points, buf.depth_min, float(opts.xi), int(opts.max_radius), buf.occupancy])
        self._launch_rows(adaptive_radius, shape, [buf.occupancy, int(opts.max_radius), float(opts.target_neighbours),
                                                   int(opts.min_radius), buf.radius])

    def render_device(self, camera: Camera, pose: Pose, options: RenderOptions | None = None):
        """Launch the kernels; results stay in device buffers. Returns (buffers, rendered camera, radius)."""
        # No CUDA graph capture: each render's pose and shading are launch arguments, which a graph would need
        # in device memory, and a view's launches (a fill and three to seven kernels) cost little beside its
        # kernels (H200, 4K from 20 M points at r = 3, three kernels: 1.26 ms a render, of which the kernels take
        # 1.24; benchmarks/RESULTS.md, stop 5)
        wp = self.wp
        opts = options or self.options
        cam = camera if opts.scale == 1.0 else camera.scaled(opts.scale)
        appearance = resolve_appearance(self.cloud, opts.appearance)
        if opts.mode == "direct" and appearance in ("headlight", "sky"):
            appearance = "depth"  # direct projection has no surface normals to shade
        params, rays = self._camera_arrays(cam, opts.near)
        buf = self._buffers_for(cam)
        points = self._points_for(appearance)
        R, t = self._local_pose(pose)
        shape = (cam.height, cam.width)
        self._zbuffer(buf, points, R, t, params, float(opts.far))
        self._launch_rows(resolve_zbuffer, shape, [buf.keys, points, self.order, R, t, buf.pixel_points,
                                                   buf.pixel_index])
        sp = ShadeParams()
        sp.R, sp.t, sp.xi, sp.xi_rel, sp.depth_ref = R, t, float(opts.xi), float(opts.xi_rel), float(opts.depth_ref)
        sp.plane_layer = int(opts.foreground == "plane")
        sp.up_cam = wp.vec3(*(pose.R @ np.asarray(opts.up_world, dtype=np.float64)).astype(np.float32))
        sp.mode = SHADE_MODES[appearance]
        sp.idw_px = float(opts.idw_px) if opts.weights == "image" else 0.0
        sp.focal = float(cam.fx)
        if opts.mode == "direct":
            wp.launch(kernel=direct_render, dim=shape, inputs=[buf.pixel_points, buf.pixel_index, sp, buf.maps],
                      device=self.device)
            if appearance == "depth":
                self._depth_shade_direct(buf, opts.depth_ref)
            return buf, cam, 0
        if self.device == "cpu":  # the CPU's window passes step over empty pixels (kernels.neighbor.ZImage)
            self._launch_rows(occupied_runs, buf.padded_points.shape, [buf.padded_points, buf.image.next_col],
                              per_row=True)
        if opts.radius is None:
            self._adaptive_radius(buf, opts)
            radius = -1
            self._launch_rows(neighbor_render_adaptive, shape,
                              [buf.image, MAX_RADIUS, buf.pixel_index, buf.radius, rays, int(opts.max_radius),
                               sp, buf.maps])
        else:
            radius = int(opts.radius)
            if self.use_tiled and radius <= TILE_RADIUS:
                grid = (-(-cam.height // BLOCK_Y), -(-cam.width // BLOCK_X))
                wp.launch_tiled(kernel=TILED_KERNELS[radius], dim=grid,
                                inputs=[buf.padded_points, MAX_RADIUS, buf.pixel_index, rays, sp, buf.maps],
                                block_dim=BLOCK_THREADS, device=self.device)
            else:
                self._window_min(buf, radius)
                self._launch_rows(neighbor_render, shape,
                                  [buf.image, MAX_RADIUS, buf.pixel_index, buf.depth_min, rays, radius, sp,
                                   buf.maps])
        return buf, cam, radius

    def _zbuffer(self, buf: _Buffers, points, R, t, params, far: float) -> None:
        """The nearest point per pixel into buf.keys. On the CPU each thread projects its own range of the points
        into its own keys (Warp's CPU atomics are not atomic across threads), merged by their minimum after: the
        same keys as one launch over all points."""
        wp = self.wp
        key_images = [buf.keys, *buf.more_keys]
        first = np.linspace(0, len(self.cloud), len(key_images) + 1).astype(int)

        def project(part: int) -> None:
            key_images[part].fill_(wp.uint64(0xFFFFFFFFFFFFFFFF))
            count = int(first[part + 1] - first[part])
            if count:
                wp.launch(kernel=zbuffer_points, dim=count, inputs=[points, int(first[part]), R, t, params, far],
                          outputs=[key_images[part]], device=self.device)

        if len(key_images) == 1:
            project(0)
            return
        for future in [_band_pool(os.getpid(), self.cpu_threads).submit(project, k) for k in range(len(key_images))]:
            future.result()
        for other in buf.more_keys:
            self._launch_rows(merge_keys, buf.keys.shape, [buf.keys, other])

    def _launch_rows(self, kernel, shape: tuple[int, int], inputs: list, per_row: bool = False) -> None:
        """Launch a per-pixel kernel (per_row: a per-row one) whose last input is its first row: at once on CUDA,
        in row bands on self.cpu_threads threads on the CPU (Warp's CPU launches release the GIL and write
        disjoint pixels)."""
        wp = self.wp
        height, width = shape
        bands = min(height, self.cpu_threads * BANDS_PER_THREAD) if self.cpu_threads > 1 else 1
        dims = (lambda rows: (rows,)) if per_row else (lambda rows: (rows, width))
        if bands == 1:
            wp.launch(kernel=kernel, dim=dims(height), inputs=[*inputs, 0], block_dim=SIMT_BLOCK, device=self.device)
            return
        rows = np.linspace(0, height, bands + 1).astype(int)
        pool = _band_pool(os.getpid(), self.cpu_threads)
        futures = [pool.submit(wp.launch, kernel=kernel, dim=dims(int(b - a)), inputs=[*inputs, int(a)],
                               device=self.device) for a, b in zip(rows[:-1], rows[1:])]
        for future in futures:
            future.result()

    def _depth_shade_direct(self, buf: _Buffers, depth_ref: float) -> None:
        depth = buf.depth.numpy()
        gray = np.where(depth > 0, np.minimum(1.0, depth_ref / np.maximum(depth, 1e-6)), 0.0).astype(np.float32)
        buf.gray.assign(gray)

    # ------------------------------------------------------------------- API
    def render(self, camera: Camera, pose: Pose, options: RenderOptions | None = None) -> RenderResult:
        """Render one view; maps on the host (world xyz in float64)."""
        opts = options or self.options
        buf, cam, radius = self.render_device(camera, pose, opts)
        depth = buf.depth.numpy()
        nan = np.float32(np.nan)
        if opts.mode == "direct":
            valid = buf.pixel_index.numpy() >= 0
            normal = np.full(depth.shape + (3,), nan)
        else:
            valid = buf.count.numpy() > 0
            normal = np.where(valid[..., None], buf.normal.numpy(), nan)
        # one masked pass a map, not a copy and an assignment through ~valid (1280x1024 on the CPU: 57 -> 49 ms)
        xyz = np.full(depth.shape + (3,), np.nan)
        np.add(buf.xyz_local.numpy(), self.cloud.origin, out=xyz, where=valid[..., None])
        gray = np.clip(np.where(valid, buf.gray.numpy(), np.float32(0.0)), 0.0, 1.0)
        source = np.where(valid, buf.source.numpy(), -1).astype(np.int64)
        log.debug("rendered %dx%d on %s (mode %s, radius %s): %.1f%% of pixels", cam.width, cam.height, self.device,
                  opts.mode, "adaptive" if radius < 0 else radius, 100.0 * valid.mean())
        return RenderResult(cam, pose, gray, np.where(valid, depth, nan), xyz, normal, source, valid, radius)

    def render_many(self, camera: Camera, poses: Iterable[Pose], options: RenderOptions | None = None,
                    in_flight: int = 2) -> Iterator[RenderResult]:
        """Render each pose, in order, reusing the uploaded cloud and rays; up to `in_flight` renders run at once in
        threads, each with device images of its own for the call, so that one view's host maps overlap another's
        kernels (12 hku-mlcc views at 1280x1024 on the 2-core CPU: 6.21 s one at a time, 5.67 s two at a time,
        5.79 s three; on an H100 1.7-2.0x for two, 2.3-2.6x for three; benchmarks/bench_render_many.py).
        in_flight=1 renders in the caller's thread, into its images."""
        if in_flight < 1:
            raise InputError(f"in_flight must be >= 1, got {in_flight}")
        if in_flight == 1:
            for pose in poses:
                yield self.render(camera, pose, options)
            return
        with ThreadPoolExecutor(max_workers=in_flight, thread_name_prefix="roadreg-render") as pool:
            pending: deque = deque()
            for pose in poses:
                if len(pending) == in_flight:
                    yield pending.popleft().result()
                pending.append(pool.submit(self.render, camera, pose, options))
            while pending:
                yield pending.popleft().result()
