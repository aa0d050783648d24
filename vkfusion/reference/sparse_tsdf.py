"""numpy reference of the sparse voxel-block map (shaders/block_*.comp, sparse_tsdf_integrate.comp,
sparse_raycast.comp, sparse_mc_*.comp; storage in shaders/include/block_map.glsl).

The sparse map is the dense map's rule on the infinite world grid: world voxel v has its centre at
(v + 0.5) * voxel_size_m, block b = floor(v / 8) holds voxels 8 b .. 8 b + 7. A frame allocates and
lists (visible) every block `vkfusion.reference.tsdf.mark_bricks` marks on that grid (origin at
the world origin, no bounds) and every allocated block in front of the measured surface
(`vkfusion.reference.tsdf.view_front`), integrates the listed blocks with the dense rule, and everything
else (raycast, render, marching cubes) sees unallocated blocks as unobserved voxels. So each
reference here turns the blocks into a dense box (`to_dense`) and applies the dense reference.
A map is held as a dict {block (bx, by, bz): (tsdf (8, 8, 8) float32, weight (8, 8, 8) float32)}
indexed [x, y, z] within the block.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..camera import Intrinsics
from . import raycast as ref_raycast
from . import tsdf as ref_tsdf

BLOCK = 8
Blocks = dict  # {(bx, by, bz): (tsdf (8, 8, 8), weight (8, 8, 8))}


def block_hash(b) -> int:
    """The 32-bit block hash of shaders/include/block_map.glsl."""
    x, y, z = (np.uint32(int(v) & 0xFFFFFFFF) for v in b)
    with np.errstate(over="ignore"):
        h = (x * np.uint32(0x8DA6B343)) ^ (y * np.uint32(0xD8163841)) ^ (z * np.uint32(0xCB1AB31F))
        h ^= h >> np.uint32(16)
        h = h * np.uint32(0x85EBCA6B)
        h ^= h >> np.uint32(13)
        h = h * np.uint32(0xC2B2AE35)
        h ^= h >> np.uint32(16)
    return int(h)


EMPTY_ENTRY = 0xFFFFFFFF


def find_slot(table: np.ndarray, keys: np.ndarray, b) -> Optional[int]:
    """Slot of block b in a downloaded hash table (linear probing from block_hash(b)), None when
    absent. keys: (N, 3) block coordinates per slot."""
    mask = len(table) - 1
    e = block_hash(b) & mask
    for _ in range(len(table)):
        s = int(table[e])
        if s == EMPTY_ENTRY:
            return None
        if s < len(keys) and tuple(keys[s]) == tuple(b):
            return s
        e = (e + 1) & mask
    return None


def neighbors(keys: np.ndarray) -> np.ndarray:
    """(N, 27) expected neighbour table: slot of block keys[s] + offset(n), 0xffffffff where
    unallocated; n = (dx + 1) + 3 (dy + 1) + 9 (dz + 1)."""
    index = {tuple(k): i for i, k in enumerate(np.asarray(keys))}
    out = np.full((len(keys), 27), EMPTY_ENTRY, np.uint32)
    for s, k in enumerate(np.asarray(keys)):
        for n in range(27):
            d = np.array([n % 3, (n // 3) % 3, n // 9]) - 1
            out[s, n] = index.get(tuple(k + d), EMPTY_ENTRY)
    return out


def visible_blocks(depth_m: np.ndarray, intr: Intrinsics, T_world_cam: np.ndarray, voxel_size_m: float,
                   truncation_m: float) -> ref_tsdf.MarkedBricks:
    """The blocks one integration allocates and integrates (sure / maybe, as mark_bricks)."""
    return ref_tsdf.mark_bricks(depth_m, intr, T_world_cam, (0.0, 0.0, 0.0), voxel_size_m, truncation_m, None)


def listed_blocks(blocks, depth_m: np.ndarray, intr: Intrinsics, T_world_cam: np.ndarray, voxel_size_m: float,
                  truncation_m: float) -> ref_tsdf.MarkedBricks:
    """The blocks one integration lists (block_list.comp): those it allocates (`visible_blocks`)
    and the allocated ones (`blocks`: keys of the map before it) in front of the measured
    surface (vkfusion.reference.tsdf.view_front)."""
    marked = visible_blocks(depth_m, intr, T_world_cam, voxel_size_m, truncation_m)
    stored = np.asarray(list(blocks), np.int64).reshape(-1, 3)
    return ref_tsdf.listed_bricks(marked, stored, depth_m, intr, T_world_cam, (0.0, 0.0, 0.0), voxel_size_m)


def bounding_blocks(blocks) -> tuple[np.ndarray, tuple[int, int, int]]:
    """(first block (3,), shape in blocks) of the box holding every listed block."""
    b = np.asarray(list(blocks), np.int64).reshape(-1, 3)
    lo, hi = b.min(axis=0), b.max(axis=0)
    return lo, tuple(int(n) for n in hi - lo + 1)


def to_dense(blocks: Blocks, first_block: np.ndarray, shape_blocks) -> tuple[np.ndarray, np.ndarray]:
    """(tsdf, weight) dense arrays of the box of blocks from first_block (shape in blocks);
    +1 / 0 outside the allocated blocks."""
    shape = tuple(int(n) * BLOCK for n in shape_blocks)
    t = np.ones(shape, np.float32)
    w = np.zeros(shape, np.float32)
    for b, (bt, bw) in blocks.items():
        o = (np.asarray(b) - first_block) * BLOCK
        if np.any(o < 0) or np.any(o + BLOCK > np.asarray(shape)):
            continue
        sl = tuple(slice(int(a), int(a) + BLOCK) for a in o)
        t[sl], w[sl] = bt, bw
    return t, w


def allocated_mask(blocks, first_block: np.ndarray, shape_blocks) -> np.ndarray:
    """(BX, BY, BZ) bool: the allocated blocks of the box."""
    m = np.zeros(tuple(int(n) for n in shape_blocks), bool)
    for b in blocks:
        o = np.asarray(b) - first_block
        if np.all(o >= 0) and np.all(o < np.asarray(shape_blocks)):
            m[tuple(o)] = True
    return m


def integrate(blocks: Blocks, depth_m: np.ndarray, intr: Intrinsics, T_world_cam: np.ndarray, voxel_size_m: float,
              truncation_m: float, max_weight: float, weighting: str = "constant"):
    """One sparse integration -> (new blocks dict, ambiguous dict {block: (8, 8, 8) bool},
    visible MarkedBricks). The sure-visible blocks are allocated (new ones start empty) and they
    and the allocated blocks in front of the measured surface (`listed_blocks`) are integrated with
    the dense rule; blocks only maybe visible or maybe listed are ambiguous throughout."""
    vis = visible_blocks(depth_m, intr, T_world_cam, voxel_size_m, truncation_m)
    stored = np.asarray(list(blocks), np.int64).reshape(-1, 3)
    listed = ref_tsdf.listed_bricks(vis, stored, depth_m, intr, T_world_cam, (0.0, 0.0, 0.0), voxel_size_m)
    maybe = {tuple(b) for b in vis.maybe}
    sure = {tuple(b) for b in vis.sure}
    listed_sure, listed_maybe = {tuple(b) for b in listed.sure}, {tuple(b) for b in listed.maybe}
    every = set(blocks) | maybe
    if not every:
        return dict(blocks), {}, vis
    first, shape = bounding_blocks(every)
    full = {**{b: (np.ones((BLOCK,) * 3, np.float32), np.zeros((BLOCK,) * 3, np.float32)) for b in maybe}, **blocks}
    t, w = to_dense(full, first, shape)
    origin = first * BLOCK * voxel_size_m
    rel = lambda s: np.asarray(sorted(s), np.int64).reshape(-1, 3) - first  # noqa: E731
    r = ref_tsdf.integrate(t, w, depth_m, intr, T_world_cam, origin, voxel_size_m, truncation_m, max_weight,
                           weighting, bricks=ref_tsdf.MarkedBricks(rel(listed_sure), rel(listed_maybe)))
    ambiguous_mask = r.ambiguous | ref_tsdf.brick_mask(rel((maybe - sure) | (listed_maybe - listed_sure)), t.shape)
    out, amb = {}, {}
    for b in set(blocks) | sure:
        sl = tuple(slice(int(a), int(a) + BLOCK) for a in (np.asarray(b) - first) * BLOCK)
        out[b] = (r.tsdf[sl], r.weight[sl])
        amb[b] = ambiguous_mask[sl]
    return out, amb, vis


def region(blocks: Blocks, origin_voxel, shape) -> tuple[np.ndarray, np.ndarray]:
    """(tsdf, weight) of the box of world voxels origin_voxel + [0, shape) (+1 / 0 unallocated)."""
    o = np.asarray(origin_voxel, np.int64)
    shape = tuple(int(n) for n in shape)
    first = o // BLOCK
    last = (o + np.asarray(shape) - 1) // BLOCK
    t, w = to_dense(blocks, first, tuple(last - first + 1))
    sl = tuple(slice(int(a), int(a) + n) for a, n in zip(o - first * BLOCK, shape))
    return t[sl], w[sl]


def grid(blocks: Blocks, voxel_size_m: float, truncation_m: float, margin_blocks: int = 1) -> ref_raycast.Grid:
    """The blocks as a dense reference Grid (one empty block of margin around them) whose brick
    occupancy is the allocated blocks: what the sparse raycast skips."""
    first, shape = bounding_blocks(blocks)
    first = first - margin_blocks
    shape = tuple(n + 2 * margin_blocks for n in shape)
    t, w = to_dense(blocks, first, shape)
    g = ref_raycast.Grid(t, w, first * BLOCK * voxel_size_m, voxel_size_m, truncation_m)
    g.bricks = allocated_mask(blocks, first, shape)
    return g


def raycast(blocks: Blocks, voxel_size_m: float, truncation_m: float, intr: Intrinsics, T_world_cam: np.ndarray,
            min_depth_m: float = 0.0, max_depth_m: float = np.inf, hint_depth_m: Optional[np.ndarray] = None,
            hint_window_m: float = 0.1):
    """As vkfusion.reference.raycast.raycast over `grid(blocks)` (rays skip unallocated blocks)."""
    return ref_raycast.raycast(grid(blocks, voxel_size_m, truncation_m), intr, T_world_cam, min_depth_m, max_depth_m,
                               hint_depth_m, hint_window_m)


def from_arrays(keys: np.ndarray, tsdf_packed: np.ndarray, max_weight: float) -> Blocks:
    """Blocks dict of a map's download (keys (N, 3), packed voxels (N, 512), local index
    x + 8 (y + 8 z))."""
    from ..voxel_grid import unpack_voxels

    out = {}
    for k, packed in zip(np.asarray(keys), np.asarray(tsdf_packed)):
        t, w = unpack_voxels(packed, max_weight)
        out[tuple(int(v) for v in k)] = (t.reshape(BLOCK, BLOCK, BLOCK).transpose(2, 1, 0),
                                         w.reshape(BLOCK, BLOCK, BLOCK).transpose(2, 1, 0))
    return out
