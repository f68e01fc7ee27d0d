"""../shared/bench/reference_render.py as the benchmarks use it: its renders on frustum points, and the machine
yardstick, its time for one fixed render, which whole-registration timings quote beside their own.

This machine's speed varies from day to day by a factor of three with unchanged code (benchmarks/RESULTS.md),
so a registration time means little without a figure of the machine's speed taken in the same process. The
yardstick is render-bound: on a slow day, work that renders less slowed less than it did (stop 24: the line
features 1.8 times, the yardstick 3 times).
"""
from __future__ import annotations

import importlib.util
import statistics
import time
from pathlib import Path

import numpy as np

from roadreg.camera import Camera
from roadreg.device import init_warp

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "bench" / "reference_render.py"
# the yardstick's render and its time on the 2-core CPU's quiet days (stops 4 and 14, RESULTS.md)
YARDSTICK = {"points": 3_000_000, "width": 1280, "height": 1024, "radius": 3, "xi": 0.5}
YARDSTICK_USUAL_S = (1.04, 1.18)


def load_reference(path: Path = REFERENCE):
    spec = importlib.util.spec_from_file_location("reference_render", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def frustum_points(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n camera-frame points (n, 3) in a frustum 5-200 m deep, as the reference's own benchmark draws them, and
    their intensities (n,)."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(5, 200, n).astype(np.float32)
    x = (rng.uniform(-1, 1, n) * z * 0.9).astype(np.float32)
    y = (rng.uniform(-0.2, 1, n) * z * 0.5).astype(np.float32)
    return np.stack([x, y, z], 1), rng.uniform(0, 1, n).astype(np.float32)


def frustum_camera(width: int, height: int) -> Camera:
    """The pinhole camera the frustum points are drawn for: focal 0.8 width (px), centred principal point."""
    f = width * 0.8
    return Camera(width, height, [[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1]])


def timed(fn, wp, reps: int, runs: int) -> float:
    """Median over runs of the mean seconds per call, after one warm-up call."""
    fn()
    wp.synchronize()
    samples = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        wp.synchronize()
        samples.append((time.perf_counter() - t0) / reps)
    return statistics.median(samples)


class ReferenceRender:
    """The reference renderer's z-buffer and full render of camera-frame points (n, 3) with values (n,), uploaded
    once, seen by a pinhole camera at the identity pose whose size `use_camera` sets."""

    def __init__(self, ref, wp, pts: np.ndarray, vals: np.ndarray, device: str):
        self.ref, self.wp, self.device, self.n = ref, wp, device, len(pts)
        self.pts = wp.array(pts, dtype=wp.vec3, device=device)
        self.vals = wp.array(vals, dtype=float, device=device)
        self.R = wp.mat33(*np.eye(3, dtype=np.float32).ravel())
        self.t = wp.vec3(0.0, 0.0, 0.0)

    def use_camera(self, width: int, height: int, f: float) -> None:
        """Render at width x height with focal f (px) from now on."""
        wp = self.wp
        self.width, self.height, self.f = width, height, f
        self.zb = wp.empty((height, width), dtype=wp.uint64, device=self.device)
        self.out = wp.empty((height, width), dtype=float, device=self.device)
        self.pm = wp.empty((height, width), dtype=wp.vec3, device=self.device)

    def zbuffer(self) -> None:
        wp, W, H, f = self.wp, self.width, self.height, self.f
        self.zb.fill_(wp.uint64(0xFFFFFFFFFFFFFFFF))
        wp.launch(self.ref.project_zbuf, dim=self.n,
                  inputs=[self.pts, self.R, self.t, f, f, W / 2, H / 2, W, H, self.zb], device=self.device)

    def render(self, radius: int, xi: float) -> None:
        W, H, f = self.width, self.height, self.f
        self.zbuffer()
        self.wp.launch(self.ref.neighbor_render, dim=(H, W),
                       inputs=[self.zb, self.pts, self.vals, self.R, self.t, f, f, W / 2, H / 2, W, H, radius, xi,
                               self.out, self.pm], device=self.device)


class Yardstick:
    """The machine yardstick on `device`: read when made (before_s) and again by `read_again` (after_s), each the
    median of runs of reps renders of YARDSTICK by the reference renderer at `path`, in seconds."""

    def __init__(self, device: str, path: Path = REFERENCE, reps: int = 2, runs: int = 3):
        if not path.is_file():
            raise SystemExit(f"{path}: no reference renderer there for the machine yardstick (pass --reference)")
        self.device, self.reps, self.runs = device, reps, runs
        self._wp = init_warp()
        y = YARDSTICK
        pts, vals = frustum_points(y["points"])
        self._render = ReferenceRender(load_reference(path), self._wp, pts, vals, device)
        self._render.use_camera(y["width"], y["height"], frustum_camera(y["width"], y["height"]).fx)
        self.before_s = self._read()
        self.after_s = float("nan")

    def _read(self) -> float:
        return timed(lambda: self._render.render(YARDSTICK["radius"], YARDSTICK["xi"]), self._wp, self.reps, self.runs)

    def read_again(self) -> None:
        self.after_s = self._read()

    @property
    def mean_s(self) -> float:
        return (self.before_s + self.after_s) / 2

    def line(self) -> str:
        """Both readings as the benchmarks print them (the quiet days' figure is the CPU's)."""
        y = YARDSTICK
        line = (f"machine yardstick (reference renderer on {self.device}, {y['points']:,} points, "
                f"{y['width']}x{y['height']}, r = {y['radius']}): {self.before_s * 1e3:.4g} ms before the runs, "
                f"{self.after_s * 1e3:.4g} ms after")
        if self.device == "cpu":
            lo, hi = YARDSTICK_USUAL_S
            line += f"; {lo:.2f}-{hi:.2f} s on this 2-core machine's quiet days"
        return line
