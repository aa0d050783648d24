"""Scene extent from ground truth: a fusion volume that covers what a sequence sees.

Evaluation helper only (it needs ground-truth poses): benchmarks and acceptance runs use it to
give every system the same scene extent. World = the first camera, as in `KinectFusion`.
"""
from __future__ import annotations

import math

import numpy as np

from ..config import FusionConfig
from ..se3 import inverse

ONE_SLAB_VOXELS = 2 ** 25


def scene_points_first_camera(loader, every: int = 25, pixel_step: int = 8) -> np.ndarray:
    """(N, 3) points of every `every`-th frame's depth (every `pixel_step`-th pixel), moved with
    ground truth into the first frame's camera coordinates. Raises ValueError without ground truth."""
    K = loader.intrinsics
    v, u = np.mgrid[0:K.height:pixel_step, 0:K.width:pixel_step]
    T_first_world, points = None, []
    for i, frame in enumerate(loader):
        if frame.T_world_cam_gt is None:
            raise ValueError(f"frame {frame.index} has no ground truth; the scene extent needs it")
        if T_first_world is None:
            T_first_world = inverse(frame.T_world_cam_gt)
        if i % every:
            continue
        z = frame.depth_m[v, u].astype(np.float64)
        ok = z > 0
        p = np.stack([(u[ok] - K.cx) * z[ok] / K.fx, (v[ok] - K.cy) * z[ok] / K.fy, z[ok], np.ones(ok.sum())])
        points.append((T_first_world @ frame.T_world_cam_gt @ p)[:3].T)
    return np.concatenate(points)


def covering_config(loader, voxel_size_m: float = 0.01, margin_m: float = 0.1, **fields) -> FusionConfig:
    """FusionConfig whose volume (cubic voxels of voxel_size_m) covers the 1st-99th percentile box of
    the scene in first-camera coordinates plus `margin_m`; other FusionConfig fields from `fields`."""
    points = scene_points_first_camera(loader)
    lo = np.percentile(points, 1, axis=0) - margin_m
    hi = np.percentile(points, 99, axis=0) + margin_m
    resolution = tuple(int(math.ceil(e / voxel_size_m)) for e in hi - lo)
    fields.setdefault("color", False)
    return FusionConfig(volume_resolution=resolution, volume_size_m=tuple(r * voxel_size_m for r in resolution),
                        volume_origin_m=tuple(lo), **fields)
