"""Which voxel blocks a camera view can reach: the test that decides what the sparse map keeps on
the device (vkfusion.maps.SparseTSDFVolume.prepare_view).

A block can be reached when its bounding sphere, grown by margin_m, meets the view frustum: the
pinhole's image rectangle (half a pixel beyond the pixel centres at either edge) between camera
depth 0 and max_depth_m. Integration only touches blocks within the truncation band of depth up to
max_depth_m, and the tracking raycast only those along its rays up to it, so with margin_m >= the
truncation no block either needs is left out.

With the frame's depth image the test also knows what lies behind the measured surface: a block
whose grown sphere starts (in camera z) beyond the deepest valid depth of every image tile it can
project onto (the tiles of DEPTH_TILE_PX pixels, grown by one tile on each side) is hidden. Neither
integration (which fuses voxels up to one truncation behind the measured depth) nor the tracking
raycast with its depth hint (which searches hint +- 1.5 truncations, the hint of a pixel with none
taken from its 3x3 neighbourhood) can reach it, so the rooms behind a wall need not be on the
device while the camera looks at the wall.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..camera import Intrinsics

BLOCK_SIZE = 8
DEPTH_TILE_PX = 16


class DepthTiles:
    """The deepest valid depth per image tile of DEPTH_TILE_PX pixels, as the maximum over each
    tile and its 8 neighbours, with a 2-D sparse table for the maximum over any tile rectangle.

    depth_m: (H, W) metres, 0 (or not finite) = invalid. An all-invalid tile holds 0."""

    def __init__(self, depth_m: np.ndarray, tile_px: int = DEPTH_TILE_PX) -> None:
        depth = np.asarray(depth_m, np.float32)
        if depth.ndim != 2 or depth.size == 0:
            raise ValueError(f"depth_m must be a non-empty (H, W) image, got shape {depth.shape}")
        self.tile_px = int(tile_px)
        h, w = depth.shape
        th, tw = -(-h // self.tile_px), -(-w // self.tile_px)
        padded = np.zeros((th * self.tile_px, tw * self.tile_px), np.float32)
        padded[:h, :w] = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0)
        tiles = padded.reshape(th, self.tile_px, tw, self.tile_px).max(axis=(1, 3))
        grown = np.pad(tiles, 1)
        tiles = np.max([grown[dy:dy + th, dx:dx + tw] for dy in range(3) for dx in range(3)], axis=0)
        self.shape = (th, tw)
        self._table = _sparse_table(tiles)

    def max_over(self, y0: np.ndarray, y1: np.ndarray, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """Deepest depth over the inclusive tile rectangles [y0, y1] x [x0, x1] (int arrays, in range)."""
        ky = _floor_log2(y1 - y0 + 1)
        kx = _floor_log2(x1 - x0 + 1)
        t = self._table
        ya, yb = y0, y1 - (1 << ky) + 1
        xa, xb = x0, x1 - (1 << kx) + 1
        return np.maximum(np.maximum(t[ky, kx, ya, xa], t[ky, kx, ya, xb]),
                          np.maximum(t[ky, kx, yb, xa], t[ky, kx, yb, xb]))


def _floor_log2(n: np.ndarray) -> np.ndarray:
    return (np.frexp(np.asarray(n, np.float64))[1] - 1).astype(np.int64)


def _sparse_table(tiles: np.ndarray) -> np.ndarray:
    """(KY, KX, th, tw): entry [ky, kx, y, x] = max of tiles[y:y + 2^ky, x:x + 2^kx] (clipped)."""
    th, tw = tiles.shape
    levels_y, levels_x = int(_floor_log2(th)) + 1, int(_floor_log2(tw)) + 1
    table = np.zeros((levels_y, levels_x, th, tw), np.float32)
    table[0, 0] = tiles
    for kx in range(1, levels_x):
        prev, step = table[0, kx - 1], 1 << (kx - 1)
        table[0, kx] = prev
        table[0, kx, :, :tw - step] = np.maximum(prev[:, :tw - step], prev[:, step:])
    for ky in range(1, levels_y):
        prev, step = table[ky - 1], 1 << (ky - 1)
        table[ky] = prev
        table[ky, :, :th - step] = np.maximum(prev[:, :th - step], prev[:, step:])
    return table


def blocks_in_view(keys: np.ndarray, voxel_size_m: float, intrinsics: Intrinsics, T_world_cam: np.ndarray,
                   max_depth_m: float, margin_m: float, depth_tiles: Optional[DepthTiles] = None) -> np.ndarray:
    """(N,) bool for (N, 3) int block coordinates (block b holds world voxels 8 b .. 8 b + 7, world
    voxel v centred at (v + 0.5) voxel_size_m): True where the block can be in view (see above);
    with depth_tiles (DepthTiles of the view's depth image, at the intrinsics' size) blocks hidden
    behind the measured surface are not."""
    keys = np.asarray(keys).reshape(-1, 3)
    if len(keys) == 0:
        return np.zeros(0, bool)
    side = BLOCK_SIZE * voxel_size_m
    r = 0.5 * np.sqrt(3.0) * side + margin_m
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    p = ((keys + 0.5) * side - t) @ R  # camera frame (R^T (c - t) for each row)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    k = intrinsics
    inside = (z > -r) & (z < max_depth_m + r)
    # side planes through the optical centre: x / z in [lo, hi] (and y; a negative focal length
    # mirrors the image, swapping the two); signed distances to them
    for coord, a, b in ((x, (-0.5 - k.cx) / k.fx, (k.width - 0.5 - k.cx) / k.fx),
                        (y, (-0.5 - k.cy) / k.fy, (k.height - 0.5 - k.cy) / k.fy)):
        lo, hi = min(a, b), max(a, b)
        inside &= (coord - lo * z) / np.hypot(1.0, lo) > -r
        inside &= (hi * z - coord) / np.hypot(1.0, hi) > -r
    if depth_tiles is not None:
        ahead = np.flatnonzero(inside & (z - r > 0))  # spheres wholly in front of the camera
        inside[ahead] = ~_hidden(p[ahead], r, intrinsics, depth_tiles)
    return inside


def _hidden(p: np.ndarray, r: float, k: Intrinsics, tiles: DepthTiles) -> np.ndarray:
    """For camera-frame sphere centres p ((M, 3), z > r): True where the sphere of radius r starts
    beyond the deepest depth of the tiles its projection can cover."""
    z_near, z_far = p[:, 2] - r, p[:, 2] + r
    rects = []
    for coord, f, c, size, tiles_n in ((p[:, 0], k.fx, k.cx, k.width, tiles.shape[1]),
                                       (p[:, 1], k.fy, k.cy, k.height, tiles.shape[0])):
        # x / z over the sphere lies between the extremes of (coord -+ r) / (z -+ r)
        lo = np.minimum((coord - r) / z_near, (coord - r) / z_far)
        hi = np.maximum((coord + r) / z_near, (coord + r) / z_far)
        a, b = f * lo + c, f * hi + c
        px0, px1 = np.minimum(a, b), np.maximum(a, b)  # a negative focal length mirrors the image
        t0 = np.clip(np.floor(px0) // tiles.tile_px, 0, tiles_n - 1).astype(np.int64)
        t1 = np.clip(np.ceil(px1) // tiles.tile_px, 0, tiles_n - 1).astype(np.int64)
        rects.append((t0, np.maximum(t1, t0)))
    (x0, x1), (y0, y1) = rects
    return z_near > tiles.max_over(y0, y1, x0, x1)
