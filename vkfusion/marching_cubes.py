"""Triangle mesh of a map's TSDF zero level by marching cubes on the GPU (dense grid or sparse
blocks).

Conventions (shaders/marching_cubes_*.comp and sparse_mc_*.comp, reference
vkfusion.reference.marching_cubes): a cell is 8 neighbouring voxel centres, voxel (i, j, k) centred
at origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_size_m (the sparse map's origin is the world
origin); a cell with a corner of weight <= min_weight (or in an unallocated block) is skipped;
every crossed voxel edge is one vertex shared by all its triangles, across block seams too, so
closed surfaces come out watertight; triangles wind so that normals point towards positive TSDF
(free space).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np
import trimesh

from . import _native
from .engine import Context, default_context

_cache: dict[tuple, object] = {}  # the latest extractor only (its work buffers are large)


def _extractor(context: Context, desc: _native.GridDesc) -> _native.MarchingCubes:
    """One MarchingCubes per (context, resolution); only the latest is kept (its work buffers take
    about 1 byte per voxel, plus the output arrays)."""
    key = (id(context), tuple(desc.resolution))
    if key not in _cache:
        _cache.clear()
        _cache[key] = _native.MarchingCubes(context, desc)
    return _cache[key]


def _check_min_weight(min_weight: float, max_weight: float) -> float:
    if not (math.isfinite(min_weight) and 0.0 <= min_weight < max_weight):
        raise ValueError(f"min_weight must be finite in [0, max_weight={max_weight}), got {min_weight}")
    return float(min_weight)


def _to_trimesh(out: dict) -> trimesh.Trimesh:
    colors = None
    if out["colors"] is not None:
        packed = out["colors"]
        colors = np.stack([(packed >> s) & 0xFF for s in (0, 8, 16)], axis=1).astype(np.uint8)
    empty = len(out["positions"]) == 0  # trimesh rejects an empty normal array
    return trimesh.Trimesh(
        vertices=out["positions"].astype(np.float64),
        faces=out["triangles"].astype(np.int64),
        vertex_normals=None if empty else out["normals"].astype(np.float64),
        vertex_colors=colors,
        process=False,
    )


def extract_mesh(grid: _native.VoxelGrid, min_weight: float = 0.0,
                 context: Optional[Context] = None) -> trimesh.Trimesh:
    """Mesh of `grid`'s TSDF zero level.

    grid: the VoxelGrid (created on `context`, default: the shared default context).
    min_weight: cells with any corner weight <= min_weight (same units as GridDesc.max_weight) are
        unobserved and produce nothing; 0 keeps every observed cell.
    Returns trimesh.Trimesh(vertices (V, 3) float64 metres, faces (F, 3) int64, vertex_normals
    (V, 3) unit, vertex_colors (V, 3) uint8 RGB when the grid has colour, process=False); an empty
    surface gives 0 vertices and 0 faces.
    Raises ValueError for a non-VoxelGrid or a min_weight that is not finite in [0, max_weight).
    """
    if not isinstance(grid, _native.VoxelGrid):
        raise ValueError(f"grid must be a vkfusion._native.VoxelGrid, got {type(grid).__name__}")
    desc = grid.desc
    mc = _extractor(default_context(context), desc)
    return _to_trimesh(mc.extract(grid, _check_min_weight(min_weight, desc.max_weight)))


def extract_sparse_mesh(block_map: _native.BlockMap, min_weight: float = 0.0,
                        context: Optional[Context] = None) -> trimesh.Trimesh:
    """Mesh of a sparse map's TSDF zero level (`block_map`: SparseTSDFVolume.native.map), as
    extract_mesh returns it; vertex order: by block slot, then row, then edge."""
    return _to_trimesh(extract_sparse_arrays(block_map, min_weight, context))


def extract_sparse_arrays(block_map: _native.BlockMap, min_weight: float = 0.0,
                          context: Optional[Context] = None) -> dict:
    """The arrays of `extract_sparse_mesh`: positions (V, 3) float32 metres, normals (V, 3)
    float32, triangles (F, 3) uint32, colors (V,) packed RGBA uint32 or None, and block_first
    (N, 2) uint32: each slot's first vertex and first triangle (absent for an empty map)."""
    if not isinstance(block_map, _native.BlockMap):
        raise ValueError(f"block_map must be a vkfusion._native.BlockMap, got {type(block_map).__name__}")
    ctx = default_context(context)
    key = (id(ctx), "sparse")
    if key not in _cache:
        _cache.clear()
        _cache[key] = _native.SparseMarchingCubes(ctx)
    return _cache[key].extract(block_map, _check_min_weight(min_weight, block_map.desc.max_weight))


def last_stage_ms() -> dict[str, float]:
    """GPU milliseconds per stage (mc_classify, mc_edges, mc_scan, mc_vertices, mc_triangles) of
    the latest extract_mesh call."""
    for mc in _cache.values():
        return dict(mc.stage_ms)
    return {}
