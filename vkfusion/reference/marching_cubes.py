"""Reference for the marching_cubes_* shaders: the case table, derived from the cube's topology
(no hand-written table), and a numpy mesher with the GPU's conventions and output order.

Conventions (shared with shaders/include/mc_tables.glsl and the marching_cubes_* shaders):
- corner n of a cell is the voxel at offset (n & 1, (n >> 1) & 1, (n >> 2) & 1);
- the case index has bit n set when corner n is inside (TSDF < 0);
- edge e = 4 * axis + m runs along `axis` from the corner whose other two coordinates are the bits
  of m (lower axis first) — so its vertex is owned by that corner's voxel.

Each cube face decides its own contour independently (on an ambiguous face the two inside corners
are cut off separately), so neighbouring cells agree on every shared face and a closed surface is
watertight. The face segments chain into closed loops around the cube; each loop is triangulated
without diagonals between two edges of one face (those pairs exist in the neighbouring cell too),
wound so that normals point towards the outside (positive TSDF).
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from vkfusion.voxel_grid import unpack_colors, unpack_voxels


def corner_position(n: int) -> np.ndarray:
    return np.array([n & 1, (n >> 1) & 1, (n >> 2) & 1], dtype=np.float64)


def edge_corners(e: int) -> tuple[int, int]:
    """(start corner, end corner) of edge e."""
    axis, m = divmod(e, 4)
    others = [a for a in range(3) if a != axis]
    start = ((m & 1) << others[0]) | ((m >> 1) << others[1])
    return start, start | (1 << axis)


def edge_between(c0: int, c1: int) -> int:
    for e in range(12):
        if set(edge_corners(e)) == {c0, c1}:
            return e
    raise ValueError(f"corners {c0} and {c1} share no edge")


def edge_midpoint(e: int) -> np.ndarray:
    a, b = edge_corners(e)
    return 0.5 * (corner_position(a) + corner_position(b))


def faces() -> list[tuple[list[int], np.ndarray]]:
    """The 6 faces as (4 corners in cyclic order, outward normal)."""
    out = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for side in (0, 1):
            base = side << axis
            ring = [base, base | (1 << u), base | (1 << u) | (1 << v), base | (1 << v)]
            normal = np.zeros(3)
            normal[axis] = 1.0 if side else -1.0
            out.append((ring, normal))
    return out


def face_segments(case: int, ring: list[int]) -> list[tuple[int, int]]:
    """Unoriented contour segments (edge pairs) on one face."""
    inside = [(case >> c) & 1 for c in ring]
    ring_edges = [edge_between(ring[q], ring[(q + 1) % 4]) for q in range(4)]
    crossed = [ring_edges[q] for q in range(4) if inside[q] != inside[(q + 1) % 4]]
    if len(crossed) == 2:
        return [(crossed[0], crossed[1])]
    if len(crossed) == 4:  # ambiguous face: cut off each inside corner on its own
        return [(ring_edges[(q - 1) % 4], ring_edges[q]) for q in range(4) if inside[q]]
    return []


def orient_segment(case: int, ring: list[int], normal: np.ndarray, seg: tuple[int, int]) -> tuple[int, int]:
    """Order the segment so that direction x outward normal points into the inside region."""
    p, q = edge_midpoint(seg[0]), edge_midpoint(seg[1])
    side_dir = np.cross(q - p, normal)
    sides = {c: float(np.dot(corner_position(c) - p, side_dir)) for c in ring}
    left = [c for c in ring if sides[c] > 0]
    right = [c for c in ring if sides[c] < 0]
    cut = left if len(left) <= len(right) else right  # the smaller side is all inside or all outside
    cut_inside = (case >> cut[0]) & 1
    points_into_cut = cut is left
    return seg if points_into_cut == bool(cut_inside) else (seg[1], seg[0])


def case_loops(case: int) -> list[list[int]]:
    """Closed, oriented loops of edge indices for one case."""
    successor: dict[int, int] = {}
    for ring, normal in faces():
        for seg in face_segments(case, ring):
            a, b = orient_segment(case, ring, normal, seg)
            if a in successor:
                raise AssertionError(f"case {case}: edge {a} starts two segments")
            successor[a] = b
    if sorted(successor) != sorted(successor.values()):
        raise AssertionError(f"case {case}: segments do not close into loops")
    loops, seen = [], set()
    for start in sorted(successor):
        if start in seen:
            continue
        loop, e = [], start
        while e not in seen:
            seen.add(e)
            loop.append(e)
            e = successor[e]
        loops.append(loop)
    return loops


def edge_faces(e: int) -> set[tuple[int, int]]:
    """The two cube faces (axis, side) that contain edge e."""
    axis, start = e // 4, edge_corners(e)[0]
    return {(b, (start >> b) & 1) for b in range(3) if b != axis}


def _triangulate(loop: list[int]) -> list[tuple[int, int, int]] | None:
    """Triangles of a loop whose diagonals never join two edges of one cube face (such a pair is
    also in the neighbouring cell, so a diagonal there could be used by four triangles)."""
    if len(loop) == 3:
        return [tuple(loop)]
    first, last = loop[0], loop[-1]
    for k in range(1, len(loop) - 1):
        left, right = loop[: k + 1], loop[k:]
        if (len(left) > 2 and edge_faces(first) & edge_faces(loop[k])) or \
                (len(right) > 2 and edge_faces(loop[k]) & edge_faces(last)):
            continue
        tris_left = _triangulate(left) if len(left) > 2 else []
        tris_right = _triangulate(right) if len(right) > 2 else []
        if tris_left is not None and tris_right is not None:
            return tris_left + [(first, loop[k], last)] + tris_right
    return None


def case_triangles(case: int) -> list[tuple[int, int, int]]:
    """Triangles (edge triples, wound outwards) of one case."""
    out = []
    for loop in case_loops(case):
        tris = _triangulate(loop)
        if tris is None:
            raise AssertionError(f"case {case}: loop {loop} has no triangulation without face diagonals")
        out += tris
    return out


@functools.lru_cache(maxsize=1)
def triangle_table() -> tuple[np.ndarray, np.ndarray]:
    """(counts (256,) int, edges (256, max_triangles, 3) int with -1 padding)."""
    tris = [case_triangles(c) for c in range(256)]
    width = max(len(t) for t in tris)
    edges = np.full((256, width, 3), -1, dtype=np.int64)
    for c, t in enumerate(tris):
        if t:
            edges[c, : len(t)] = t
    return np.array([len(t) for t in tris], dtype=np.int64), edges


# ---------------------------------------------------------------------------------------------
# The mesher. A cell is 8 neighbouring voxel centres; it is valid when all 8 weights exceed
# min_weight. A voxel edge gets a vertex when its ends differ in sign and a valid cell uses it.
# GPU order: vertices by 32-voxel word along x (words in linear order), then axis, then x;
# triangles by cell in linear order, then table order.

WORD_BITS = 32


class Mesh(NamedTuple):
    vertices: np.ndarray  # (V, 3) float32 metres
    faces: np.ndarray  # (F, 3) int64
    normals: np.ndarray  # (V, 3) float32 unit
    colors: np.ndarray | None  # (V, 3) uint8, or None without colour


def min_weight_raw(min_weight: float, max_weight: float) -> int:
    """The unorm16 weight a voxel must exceed to count as observed."""
    return int(np.floor(np.clip(min_weight / max_weight, 0.0, 1.0) * 65535.0))


def _corners(flag: np.ndarray) -> list[np.ndarray]:
    """The 8 corner views of every cell, each (X-1, Y-1, Z-1), in corner order."""
    X, Y, Z = flag.shape
    return [flag[n & 1 : X - 1 + (n & 1), (n >> 1) & 1 : Y - 1 + ((n >> 1) & 1), n >> 2 : Z - 1 + (n >> 2)]
            for n in range(8)]


def _edge_needed(valid_cells: np.ndarray, crossed: np.ndarray, axis: int) -> np.ndarray:
    """Edges along `axis` (shape of `crossed`) that cross and touch at least one valid cell."""
    pad = [(0, 0) if a == axis else (1, 1) for a in range(3)]
    padded = np.pad(valid_cells, pad)
    shape = crossed.shape
    touched = np.zeros(shape, dtype=bool)
    others = [a for a in range(3) if a != axis]
    for s0 in (0, 1):
        for s1 in (0, 1):
            sl = [slice(0, shape[0]), slice(0, shape[1]), slice(0, shape[2])]
            sl[others[0]] = slice(s0, s0 + shape[others[0]])
            sl[others[1]] = slice(s1, s1 + shape[others[1]])
            touched |= padded[tuple(sl)]
    return crossed & touched


def _gradient(tsdf: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Central differences over observed neighbours (one-sided where one is missing): (X, Y, Z, 3)."""
    grad = np.zeros((*tsdf.shape, 3), dtype=np.float32)
    for a in range(3):
        n = tsdf.shape[a]
        idx = np.arange(n)
        shape = [-1 if b == a else 1 for b in range(3)]
        fwd, bwd = np.minimum(idx + 1, n - 1), np.maximum(idx - 1, 0)
        has_plus = np.take(valid, fwd, axis=a) & (idx + 1 < n).reshape(shape)
        has_minus = np.take(valid, bwd, axis=a) & (idx >= 1).reshape(shape)
        plus = np.where(has_plus, np.take(tsdf, fwd, axis=a), tsdf)
        minus = np.where(has_minus, np.take(tsdf, bwd, axis=a), tsdf)
        dist = has_plus.astype(np.float32) + has_minus.astype(np.float32)
        grad[..., a] = np.where(dist > 0, (plus - minus) / np.maximum(dist, np.float32(1)), np.float32(0))
    return grad


def _vertices(tsdf, valid, needed, origin, voxel_size, colors):
    """Vertex arrays in GPU order plus per-axis (X, Y, Z) lookup of vertex indices."""
    X, Y, Z = tsdf.shape
    words_x = -(-X // WORD_BITS)
    keys, ends = [], []
    for a in range(3):
        i, j, k = np.nonzero(needed[a])
        word = (k * Y + j) * words_x + i // WORD_BITS
        keys.append(np.stack([word, np.full_like(i, a), i % WORD_BITS]))
        ends.append(np.stack([i, j, k, np.full_like(i, a)], axis=1))
    keys, ends = np.concatenate(keys, axis=1), np.concatenate(ends)
    order = np.lexsort(keys[::-1])
    ends = ends[order]
    lookup = np.full((3, X, Y, Z), -1, dtype=np.int64)
    lookup[ends[:, 3], ends[:, 0], ends[:, 1], ends[:, 2]] = np.arange(len(ends))
    step = np.eye(3, dtype=np.int64)[ends[:, 3]]
    a_idx, b_idx = tuple(ends[:, :3].T), tuple((ends[:, :3] + step).T)
    fa, fb = tsdf[a_idx], tsdf[b_idx]
    t = (fa / (fa - fb)).astype(np.float32)[:, None]
    pos = origin + (ends[:, :3].astype(np.float32) + np.float32(0.5) + t * step.astype(np.float32)) * voxel_size
    grad = _gradient(tsdf, valid)
    g = grad[a_idx] * (np.float32(1) - t) + grad[b_idx] * t
    length = np.linalg.norm(g, axis=1, keepdims=True)
    fallback = step.astype(np.float32) * np.sign(fb - fa)[:, None]
    normals = np.where(length > 0, g / np.where(length > 0, length, 1), fallback).astype(np.float32)
    rgb = None
    if colors is not None:
        ca, cb = colors[a_idx].astype(np.float32), colors[b_idx].astype(np.float32)
        rgb = np.floor(ca * (np.float32(1) - t) + cb * t + np.float32(0.5)).astype(np.uint8)
    return pos.astype(np.float32), normals, rgb, lookup


def _faces(case: np.ndarray, active: np.ndarray, lookup: np.ndarray) -> np.ndarray:
    counts, edges = triangle_table()
    ci, cj, ck = np.nonzero(active)
    X1, Y1 = active.shape[0], active.shape[1]
    cell = ci + X1 * (cj + Y1 * ck)
    cases = case[ci, cj, ck]
    starts = np.array([edge_corners(e)[0] for e in range(12)])
    offset = np.stack([starts & 1, (starts >> 1) & 1, (starts >> 2) & 1], axis=1)
    rows, keys = [], []
    for slot in range(edges.shape[1]):
        sel = counts[cases] > slot
        tri = edges[cases[sel], slot]  # (n, 3) edge ids
        owner = np.stack([ci[sel], cj[sel], ck[sel]], axis=1)[:, None, :] + offset[tri]
        rows.append(lookup[tri // 4, owner[..., 0], owner[..., 1], owner[..., 2]])
        keys.append(np.stack([cell[sel], np.full(sel.sum(), slot)]))
    rows, keys = np.concatenate(rows), np.concatenate(keys, axis=1)
    faces = rows[np.lexsort(keys[::-1])]
    assert (faces >= 0).all(), "a triangle uses an edge without a vertex"
    return faces


def marching_cubes(packed: np.ndarray, voxel_size_m: float, origin_m, max_weight: float,
                   min_weight: float = 0.0, colors: np.ndarray | None = None) -> Mesh:
    """Mesh of the TSDF zero level of an (X, Y, Z) grid of packed voxels (vkfusion.voxel_grid).

    colors: (X, Y, Z) packed RGBA8 or None. Vertices in metres at
    origin_m + (index + 0.5) * voxel_size_m, linearly interpolated along each crossed edge.
    """
    tsdf = unpack_voxels(packed, max_weight)[0]
    valid = (packed >> 16) > min_weight_raw(min_weight, max_weight)
    origin = np.asarray(origin_m, dtype=np.float32)
    voxel_size = np.float32(voxel_size_m)
    inside = tsdf < 0
    needed = [np.zeros(packed.shape, dtype=bool) for _ in range(3)]
    if min(packed.shape) < 2:
        return _empty(colors is not None)
    valid_cells = np.logical_and.reduce(_corners(valid))
    case = sum(c.astype(np.int64) << n for n, c in enumerate(_corners(inside)))
    for a in range(3):
        sl = tuple(slice(0, s - 1) if b == a else slice(None) for b, s in enumerate(packed.shape))
        needed[a][sl] = _edge_needed(valid_cells, np.diff(inside.astype(np.int8), axis=a) != 0, a)
    rgb = None if colors is None else unpack_colors(colors)
    pos, normals, vrgb, lookup = _vertices(tsdf, valid, needed, origin, voxel_size, rgb)
    active = valid_cells & (case != 0) & (case != 255)
    faces = _faces(case, active, lookup) if active.any() else np.zeros((0, 3), dtype=np.int64)
    return Mesh(pos, faces, normals, vrgb)


def _empty(color: bool) -> Mesh:
    return Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int64), np.zeros((0, 3), np.float32),
                np.zeros((0, 3), np.uint8) if color else None)
