"""Narrow-band marching cubes of an SDF: the SDF is only sampled in blocks near the surface,
tile by tile (TILE_BLOCKS x TILE_BLOCKS x SLAB_BLOCKS blocks), so memory stays bounded for a house.

Block culling is exact for SDFs that bound the true distance from below (|sdf(x)| <= distance):
a block whose centre has |sdf| greater than its half-diagonal contains no surface, so its samples
all share the centre's sign and are filled with a constant of that sign.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import trimesh
from skimage.measure import marching_cubes

BLOCK_CELLS = 4
SLAB_BLOCKS = 16  # blocks per tile along z
TILE_BLOCKS = 128  # blocks per tile along x and y: bounds the samples held at once (a building at 1 cm)
_CHUNK = 1 << 15
# Grid offset (fraction of a cell) that keeps axis-aligned faces off the sample planes.
_GRID_OFFSET = 0.3137


def _eval(sdf: Callable, points: np.ndarray) -> np.ndarray:
    return np.concatenate([sdf(points[i:i + _CHUNK]) for i in range(0, len(points), _CHUNK)] or [np.zeros(0)])


def _sample_to_block(n_samples: int, n_blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """For each sample index, the (up to) two blocks it belongs to (equal when interior)."""
    i = np.arange(n_samples)
    return np.minimum(i // BLOCK_CELLS, n_blocks - 1), np.clip((i - 1) // BLOCK_CELLS, 0, n_blocks - 1)


def sparse_marching_cubes(sdf: Callable, lo_m: np.ndarray, hi_m: np.ndarray, spacing_m: float) -> trimesh.Trimesh:
    """Zero level set of `sdf` inside the box [lo_m, hi_m] (padded by two cells) as a mesh.

    sdf: (N, 3) float64 metres -> (N,) float64, positive in free space. Face normals of the
    result point towards positive SDF. Vertex positions are metres.
    """
    h = float(spacing_m)
    if not h > 0.0:
        raise ValueError(f"spacing_m must be positive, got {spacing_m}")
    origin = np.asarray(lo_m, dtype=np.float64) - (2.0 + _GRID_OFFSET) * h
    n = np.ceil((np.asarray(hi_m) + 2.0 * h - origin) / h).astype(int) + 1
    nb = -(-(n - 1) // BLOCK_CELLS)
    block_sdf = _block_centre_sdf(sdf, origin, h, nb)
    near = np.abs(block_sdf) <= (np.sqrt(3.0) / 2.0 * BLOCK_CELLS + 1.0) * h
    maps = [_sample_to_block(n[a], nb[a]) for a in range(3)]
    verts, faces, count = [], [], 0
    steps = (TILE_BLOCKS * BLOCK_CELLS, TILE_BLOCKS * BLOCK_CELLS, SLAB_BLOCKS * BLOCK_CELLS)
    starts = [range(0, n[a] - 1, steps[a]) for a in range(3)]
    for lo in np.stack(np.meshgrid(*starts, indexing="ij"), axis=-1).reshape(-1, 3):
        hi = np.minimum(lo + steps, n - 1)
        v, f = _tile(sdf, origin, h, lo, hi, block_sdf, near, maps)
        verts.append(v)
        faces.append(f + count)
        count += len(v)
    vertices = origin + np.concatenate(verts) * h
    return trimesh.Trimesh(vertices, np.concatenate(faces), process=True)


def _block_centre_sdf(sdf, origin, h, nb) -> np.ndarray:
    axes = [origin[a] + (np.arange(nb[a]) + 0.5) * BLOCK_CELLS * h for a in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    return _eval(sdf, grid.reshape(-1, 3)).reshape(tuple(nb))


def _tile(sdf, origin, h, lo, hi, block_sdf, near, maps):
    """Vertices (grid index units, global) and faces of the samples lo..hi (3,) (inclusive); tiles
    share their boundary samples, so each cell is in exactly one tile."""
    (ia, ib), (ja, jb), (ka, kb) = ((a[i:j + 1], b[i:j + 1]) for (a, b), i, j in zip(maps, lo, hi))
    sign = np.where(block_sdf[np.ix_(ia, ja, ka)] > 0.0, 1.0, -1.0)
    vol = (sign * BLOCK_CELLS * h).astype(np.float32)
    mask = near[ia] | near[ib]
    mask = mask[:, ja] | mask[:, jb]
    mask = mask[:, :, ka] | mask[:, :, kb]
    idx = np.argwhere(mask)
    if len(idx) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    pts = origin + (idx + lo) * h
    vol[mask] = _eval(sdf, pts)
    if vol.min() >= 0.0 or vol.max() <= 0.0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    v, f, _, _ = marching_cubes(vol, 0.0, gradient_direction="descent", allow_degenerate=False)
    return v.astype(np.float64) + lo, f.astype(np.int64)
