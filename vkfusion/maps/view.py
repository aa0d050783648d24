"""Which voxel blocks a camera view can reach: the test that decides what the sparse map keeps on
the device (vkfusion.maps.SparseTSDFVolume.prepare_view).

A block can be reached when its bounding sphere, grown by margin_m, meets the view frustum: the
pinhole's image rectangle (half a pixel beyond the pixel centres at either edge) between camera
depth 0 and max_depth_m. Integration only touches blocks within the truncation band of depth up to
max_depth_m, and the tracking raycast only those along its rays up to it, so with margin_m >= the
truncation no block either needs is left out.
"""
from __future__ import annotations

import numpy as np

from ..camera import Intrinsics

BLOCK_SIZE = 8


def blocks_in_view(keys: np.ndarray, voxel_size_m: float, intrinsics: Intrinsics, T_world_cam: np.ndarray,
                   max_depth_m: float, margin_m: float) -> np.ndarray:
    """(N,) bool for (N, 3) int block coordinates (block b holds world voxels 8 b .. 8 b + 7, world
    voxel v centred at (v + 0.5) voxel_size_m): True where the block can be in view (see above)."""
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
    # side planes through the optical centre: x / z in [lo, hi] (and y); signed distances to them
    for coord, lo, hi in ((x, (-0.5 - k.cx) / k.fx, (k.width - 0.5 - k.cx) / k.fx),
                          (y, (-0.5 - k.cy) / k.fy, (k.height - 0.5 - k.cy) / k.fy)):
        inside &= (coord - lo * z) / np.hypot(1.0, lo) > -r
        inside &= (hi * z - coord) / np.hypot(1.0, hi) > -r
    return inside
