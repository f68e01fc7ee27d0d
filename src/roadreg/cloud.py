"""The point cloud: a float64 origin plus float32 local coordinates.

World coordinates (UTM-sized values are normal) are `origin + xyz_local`; float32
keeps 1 mm within ~16 km of the origin, so readers put the origin near the data.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roadreg.errors import InputError


@dataclass(eq=False)
class PointCloud:
    """Points in the world frame.

    origin: (3,) float64, world coordinates of the local frame's origin.
    xyz_local: (N, 3) float32, points relative to `origin` (metres).
    rgb: (N, 3) uint8 or None.
    intensity: (N,) float32 or None (the sensor's raw scale).
    source: where the points came from (a path, for messages).
    n_dropped_nonfinite: points the reader dropped for NaN/inf coordinates.
    """

    origin: np.ndarray
    xyz_local: np.ndarray
    rgb: np.ndarray | None = None
    intensity: np.ndarray | None = None
    source: str = ""
    n_dropped_nonfinite: int = 0
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        self.xyz_local = np.ascontiguousarray(self.xyz_local, dtype=np.float32).reshape(-1, 3)
        n = self.xyz_local.shape[0]
        if self.rgb is not None:
            self.rgb = np.ascontiguousarray(self.rgb, dtype=np.uint8).reshape(-1, 3)
            if self.rgb.shape[0] != n:
                raise InputError(f"rgb has {self.rgb.shape[0]} rows for {n} points", self.source or None)
        if self.intensity is not None:
            self.intensity = np.ascontiguousarray(self.intensity, dtype=np.float32).reshape(-1)
            if self.intensity.shape[0] != n:
                raise InputError(f"intensity has {self.intensity.shape[0]} values for {n} points", self.source or None)

    @classmethod
    def from_world(
        cls,
        xyz_world: np.ndarray,
        rgb: np.ndarray | None = None,
        intensity: np.ndarray | None = None,
        origin: np.ndarray | None = None,
        source: str = "",
    ) -> "PointCloud":
        """Build from float64 world points (N, 3); the origin defaults to their rounded centre."""
        xyz = np.asarray(xyz_world, dtype=np.float64).reshape(-1, 3)
        if origin is None:
            origin = default_origin(xyz)
        return cls(np.asarray(origin, dtype=np.float64), (xyz - origin).astype(np.float32), rgb, intensity, source)

    def __len__(self) -> int:
        return int(self.xyz_local.shape[0])

    @property
    def xyz_world(self) -> np.ndarray:
        """(N, 3) float64 world coordinates."""
        return self.xyz_local.astype(np.float64) + self.origin

    def to_local(self, xyz_world: np.ndarray) -> np.ndarray:
        """World points (N, 3) float64 -> this cloud's local frame, float64."""
        return np.asarray(xyz_world, dtype=np.float64) - self.origin

    def select(self, mask_or_index: np.ndarray) -> "PointCloud":
        """A new cloud with the points picked by a boolean mask or an index array."""
        return PointCloud(
            self.origin.copy(),
            self.xyz_local[mask_or_index],
            None if self.rgb is None else self.rgb[mask_or_index],
            None if self.intensity is None else self.intensity[mask_or_index],
            self.source,
            self.n_dropped_nonfinite,
            dict(self.extra),
        )

    def crop_radius(self, centre_world: np.ndarray, radius: float, horizontal: bool = False) -> "PointCloud":
        """Points within `radius` m of `centre_world` (3D, or in x-y only when horizontal)."""
        d = self.xyz_local.astype(np.float64) - self.to_local(centre_world)
        if horizontal:
            d = d[:, :2]
        return self.select(np.einsum("ij,ij->i", d, d) <= radius * radius)

    def voxel_downsample(self, voxel: float) -> "PointCloud":
        """One point per occupied voxel of edge `voxel` m: the centroid, with mean colour and intensity."""
        if voxel <= 0:
            raise InputError(f"voxel size must be positive, got {voxel}")
        if len(self) == 0:
            return self.select(np.zeros(0, dtype=np.int64))
        keys = np.floor(self.xyz_local / np.float32(voxel)).astype(np.int64)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)

        def mean(values: np.ndarray) -> np.ndarray:
            values = values.astype(np.float64).reshape(len(self), -1)
            sums = np.zeros((counts.size, values.shape[1]))
            np.add.at(sums, inverse, values)
            return sums / counts[:, None]

        rgb = None if self.rgb is None else np.clip(np.round(mean(self.rgb)), 0, 255).astype(np.uint8)
        intensity = None if self.intensity is None else mean(self.intensity)[:, 0].astype(np.float32)
        return PointCloud(self.origin.copy(), mean(self.xyz_local).astype(np.float32), rgb, intensity, self.source)

    def bounds_world(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) world corners, each (3,) float64."""
        if len(self) == 0:
            raise InputError("cloud has no points", self.source or None)
        lo = self.xyz_local.min(axis=0).astype(np.float64) + self.origin
        hi = self.xyz_local.max(axis=0).astype(np.float64) + self.origin
        return lo, hi

    def statistics(self, cell: float = 1.0) -> dict:
        """Counts, bounds, fields and density (points per m^2 of occupied `cell` x `cell` ground cells)."""
        lo, hi = self.bounds_world()
        cells = np.unique(np.floor(self.xyz_local[:, :2] / np.float32(cell)).astype(np.int64), axis=0).shape[0]
        fields = ["x", "y", "z"] + (["rgb"] if self.rgb is not None else []) + (
            ["intensity"] if self.intensity is not None else []
        )
        return {
            "points": len(self),
            "dropped_nonfinite": self.n_dropped_nonfinite,
            "fields": fields,
            "origin": self.origin.tolist(),
            "min": lo.tolist(),
            "max": hi.tolist(),
            "extent": (hi - lo).tolist(),
            "occupied_area_m2": cells * cell * cell,
            "density_per_m2": len(self) / max(cells * cell * cell, 1e-12),
        }


def default_origin(xyz_world: np.ndarray) -> np.ndarray:
    """A local origin for float64 points: their bounding-box centre rounded to the metre."""
    xyz = np.asarray(xyz_world, dtype=np.float64)
    if xyz.size == 0:
        return np.zeros(3)
    return np.round((xyz.min(axis=0) + xyz.max(axis=0)) / 2.0)
