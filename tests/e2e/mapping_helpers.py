"""Helpers for the end-to-end mapping tests: volumes that cover data, mesh accuracy, pictures."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from vkfusion import TSDFVolume
from vkfusion.eval.scene_volume import backproject


def backprojected_points(frames, intrinsics, step: int = 8) -> np.ndarray:
    """World points of every `step`-th pixel of frames with ground truth: (N, 3) float64."""
    K = intrinsics
    out = []
    for f in frames:
        p = backproject(f.depth_m, K.fx, K.fy, K.cx, K.cy, step)
        out.append(p @ f.T_world_cam_gt[:3, :3].T + f.T_world_cam_gt[:3, 3])
    return np.concatenate(out)


def covering_volume(points: np.ndarray, voxel_size_m: float, margin_m: float = 0.1, color: bool = False,
                    truncation_voxels: float = 4.0, max_weight: float = 128.0) -> TSDFVolume:
    """A TSDFVolume whose box covers the 1..99th percentile of `points` plus a margin."""
    lo = np.percentile(points, 1, axis=0) - margin_m
    hi = np.percentile(points, 99, axis=0) + margin_m
    resolution = tuple(int(np.ceil(e / voxel_size_m)) for e in hi - lo)
    return TSDFVolume(resolution, voxel_size_m, tuple(lo), truncation_voxels * voxel_size_m, max_weight,
                      color=color)


def fuse_with_ground_truth(volume: TSDFVolume, frames, intrinsics) -> None:
    for f in frames:
        volume.integrate(f.depth_m, intrinsics, f.T_world_cam_gt, color=f.color)


def save_picture(volume: TSDFVolume, eye, target, up, path: Path, mode: str = "shaded") -> np.ndarray:
    from PIL import Image

    image, _ = volume.render(eye, target, up=up, fov_y_deg=60.0, width=640, height=480, near_m=0.05,
                             far_m=20.0, mode=mode)
    Image.fromarray(image).save(path)
    return image
