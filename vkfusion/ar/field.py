"""Host copy of the TSDF for particle collisions: distance and normal at arbitrary points.

`sample_sdf` is the single function through which physics reads the model, so it can later move
to the GPU without touching the particles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..maps import TSDFMap

MAX_FIELD_VOXELS = 1 << 24  # a field box holding more voxels is shrunk about its centre


@dataclass(frozen=True)
class TSDFField:
    """(X, Y, Z) float32 signed distance in metres (TSDF x truncation; +truncation where unobserved),
    voxel centres at origin_m + (i + 0.5) * voxel_size_m."""

    sdf_m: np.ndarray
    origin_m: np.ndarray
    voxel_size_m: float
    truncation_m: float

    @classmethod
    def from_map(cls, volume: TSDFMap, lo_m, hi_m) -> "TSDFField":
        """The map's TSDF over the world box lo_m .. hi_m ((3,) metres; one GPU gather), shrunk
        about its centre to at most MAX_FIELD_VOXELS voxels."""
        voxel = volume.voxel_size_m
        lo, hi = np.asarray(lo_m, np.float64), np.asarray(hi_m, np.float64)
        shape = np.maximum(np.ceil((hi - lo) / voxel), 1)
        if np.prod(shape) > MAX_FIELD_VOXELS:
            shape = np.maximum(np.floor(shape * (MAX_FIELD_VOXELS / np.prod(shape)) ** (1 / 3)), 1)
            lo = (lo + hi) / 2 - shape * voxel / 2
        origin = np.round(lo / voxel) * voxel
        dims = tuple(int(n) for n in shape)
        return cls(volume.tsdf_region(origin, dims) * np.float32(volume.truncation_m), origin, voxel,
                   volume.truncation_m)


def _trilinear(field: TSDFField, points_m: np.ndarray) -> np.ndarray:
    g = field.sdf_m
    shape = np.array(g.shape)
    x = (points_m - field.origin_m) / field.voxel_size_m - 0.5
    inside = np.all((x >= 0) & (x <= shape - 1), axis=1)
    x = np.clip(x, 0, shape - 1 - 1e-6)
    i0 = np.floor(x).astype(np.int64)
    f = x - i0
    out = np.zeros(len(points_m))
    for corner in np.ndindex(2, 2, 2):
        c = np.array(corner)
        w = np.prod(np.where(c, f, 1 - f), axis=1)
        out += w * g[i0[:, 0] + c[0], i0[:, 1] + c[1], i0[:, 2] + c[2]]
    return np.where(inside, out, field.truncation_m)


def sample_sdf(field: TSDFField, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance and surface normal at points.

    points_m: (N, 3) world metres. Returns (distance (N,) float64 metres, positive in free space,
    clamped to +-truncation; normal (N, 3) unit gradient direction, zeros where the field is flat).
    Points outside the volume are free space (distance = truncation).
    """
    p = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
    h = 0.5 * field.voxel_size_m
    offsets = np.eye(3) * h
    grad = np.stack([_trilinear(field, p + o) - _trilinear(field, p - o) for o in offsets], axis=1)
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    normal = np.where(norm > 1e-9, grad / np.maximum(norm, 1e-12), 0.0)
    return _trilinear(field, p), normal


def on_solid_ground(field: TSDFField, points_m: np.ndarray, normal: np.ndarray, reach_m: float = 0.1) -> np.ndarray:
    """(N,) bool: surface points whose neighbourhood within reach_m along the plane (unit `normal`)
    is observed surface too, i.e. not at the rim of a hole in the fused model."""
    p = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normal, dtype=np.float64)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    ok = np.ones(len(p), dtype=bool)
    for offset in (a, -a, b, -b):
        dist, _ = sample_sdf(field, p + reach_m * offset)
        ok &= np.abs(dist) < 0.5 * field.truncation_m
    return ok
