"""Meshes of any size from the sparse map: marching cubes chunk by chunk, welded across seams.

The map's blocks (on the device and in host memory alike) are grouped into chunks of
CHUNK_BLOCKS^3 blocks. Each chunk's blocks, with their existing 26 neighbours (the halo: the
cells, edges and normals of a block read its neighbours' voxels), go into a small scratch map of
its own, and the GPU marching cubes (vkfusion.marching_cubes) runs on it; the chunk keeps the
vertices and triangles of its own blocks, exactly those the whole map's extraction gives them. A
triangle of a cell on the chunk's upper faces uses vertices owned by blocks of the next chunks in
+x/+y/+z: chunks run in decreasing order of cx + cy + cz, so those chunks came first, and their
vertices on the lower faces are found by voxel edge (`edge_keys`). No vertex is written twice,
and no device buffer ever holds more than one chunk.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import Iterator, Optional

import numpy as np

from ..marching_cubes import extract_sparse_arrays
from .host_blocks import KEY_RANGE, find_rows, pack_keys

CHUNK_BLOCKS = 16
NEIGHBOR_OFFSETS = np.array([d for d in product((-1, 0, 1), repeat=3) if d != (0, 0, 0)], np.int32)
UPPER_CHUNKS = [d for d in product((0, 1), repeat=3) if d != (0, 0, 0)]
SCRATCH_BLOCKS = (CHUNK_BLOCKS + 2) ** 3  # a chunk and its halo


@dataclass
class MeshPiece:
    """One chunk's part of the mesh: its new vertices (global indices first_vertex ..
    first_vertex + V - 1) and its triangles in global vertex indices."""

    first_vertex: int
    positions: np.ndarray  # (V, 3) float32 metres
    normals: np.ndarray  # (V, 3) float32
    colors: Optional[np.ndarray]  # (V,) packed RGBA uint32, or None
    triangles: np.ndarray  # (F, 3) int64 global vertex indices


def edge_keys(positions: np.ndarray, voxel_size_m: float) -> np.ndarray:
    """(V,) int64 id of the voxel edge each vertex lies on (lower voxel index and axis): two
    chunks computing the same edge's vertex get bit-identical positions, hence the same id."""
    v = positions.astype(np.float64) / voxel_size_m - 0.5
    r = np.round(v)
    axis = np.argmax(np.abs(v - r), axis=1)
    lower = r.astype(np.int64)
    rows = np.arange(len(v))
    lower[rows, axis] = np.floor(v[rows, axis]).astype(np.int64)
    lower += 1 << 19
    return (lower[:, 0] << 42) | (lower[:, 1] << 22) | (lower[:, 2] << 2) | axis


def _chunk_order(keys: np.ndarray) -> list[tuple[tuple[int, int, int], np.ndarray]]:
    chunks = np.floor_divide(keys, CHUNK_BLOCKS)
    uniq, inverse = np.unique(chunks, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    order = sorted(range(len(uniq)), key=lambda i: (-int(uniq[i].sum()), tuple(uniq[i])))
    groups = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[groups], np.arange(len(uniq) + 1))
    return [(tuple(int(x) for x in uniq[i]), keys[groups[bounds[i]:bounds[i + 1]]]) for i in order]


def _halo(owned: np.ndarray, all_packed_sorted: np.ndarray) -> np.ndarray:
    around = (owned[:, None, :] + NEIGHBOR_OFFSETS[None]).reshape(-1, 3)
    packed = np.unique(pack_keys(around))
    packed = packed[~np.isin(packed, pack_keys(owned))]
    exists = find_rows(all_packed_sorted, np.arange(len(all_packed_sorted)), packed) >= 0
    return unpack(packed[exists])


def unpack(packed: np.ndarray) -> np.ndarray:
    """Inverse of host_blocks.pack_keys."""
    mask = (1 << 21) - 1
    k = np.stack([(packed >> 42) & mask, (packed >> 21) & mask, packed & mask], axis=1) - KEY_RANGE
    return k.astype(np.int32)


def mesh_pieces(volume, min_weight: float) -> Iterator[MeshPiece]:
    """The mesh of a SparseTSDFVolume (device and host blocks), chunk by chunk (module docstring);
    cells with a corner of weight <= min_weight are left out."""
    from .sparse_tsdf_volume import SparseTSDFVolume

    device_keys = volume.block_keys()  # read once: the map does not change while it is meshed
    keys = volume.all_block_keys()
    if len(keys) == 0:
        return
    all_sorted = np.sort(pack_keys(keys))
    scratch = SparseTSDFVolume(volume.voxel_size_m, volume.truncation_m, volume.max_weight, volume.has_color,
                               block_capacity=SCRATCH_BLOCKS, device=volume._ctx, initial_blocks=SCRATCH_BLOCKS)
    seams: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray]] = {}
    next_vertex = 0
    for chunk, owned in _chunk_order(keys):
        blocks = np.concatenate([owned, _halo(owned, all_sorted)]).astype(np.int32)
        tsdf, color = volume.blocks(blocks, device_keys)
        scratch.native.reset()
        if not scratch.native.insert_blocks(blocks, tsdf, color):
            raise RuntimeError(f"mesh chunk {chunk}: {len(blocks)} blocks exceed the scratch map")
        mesh = extract_sparse_arrays(scratch.native.map, min_weight, volume._ctx)
        if len(mesh["positions"]) == 0:
            continue
        first = mesh["block_first"]
        n_own = len(owned)
        own_v = int(first[n_own, 0]) if n_own < len(first) else len(mesh["positions"])
        own_t = int(first[n_own, 1]) if n_own < len(first) else len(mesh["triangles"])
        local = mesh["triangles"][:own_t].astype(np.int64)
        to_global = np.full(len(mesh["positions"]), -1, np.int64)
        to_global[:own_v] = next_vertex + np.arange(own_v)
        foreign = np.unique(local[local >= own_v])
        if len(foreign):
            to_global[foreign] = _find_seam(seams, chunk, edge_keys(mesh["positions"][foreign], volume.voxel_size_m))
        seams[chunk] = _lower_face_vertices(owned, first[:n_own + 1, 0], own_v, mesh["positions"],
                                            next_vertex, volume.voxel_size_m)
        colors = mesh["colors"]
        yield MeshPiece(next_vertex, mesh["positions"][:own_v], mesh["normals"][:own_v],
                        None if colors is None else colors[:own_v], to_global[local])
        next_vertex += own_v


def _lower_face_vertices(owned, block_first_v, own_v, positions, base, voxel_size_m):
    """(sorted edge ids, global indices) of the chunk's vertices in blocks on its lower faces."""
    counts = np.diff(np.append(block_first_v[:len(owned)], own_v))
    on_lower = np.any(np.mod(owned, CHUNK_BLOCKS) == 0, axis=1)
    rows = np.flatnonzero(np.repeat(on_lower, counts))
    ids = edge_keys(positions[rows], voxel_size_m)
    order = np.argsort(ids, kind="stable")
    return ids[order], base + rows[order]


def _find_seam(seams, chunk, ids: np.ndarray) -> np.ndarray:
    out = np.full(len(ids), -1, np.int64)
    for d in UPPER_CHUNKS:
        entry = seams.get((chunk[0] + d[0], chunk[1] + d[1], chunk[2] + d[2]))
        if entry is None:
            continue
        known, index = entry
        if len(known) == 0:
            continue
        at = np.minimum(np.searchsorted(known, ids), len(known) - 1)
        hit = (known[at] == ids) & (out < 0)
        out[hit] = index[at[hit]]
    if np.any(out < 0):
        raise RuntimeError(f"mesh chunk {chunk}: {int(np.sum(out < 0))} seam vertices have no owner")
    return out
