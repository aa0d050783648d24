"""The Vulkan -> GL hand-off: fused-model images for the GL side, through host memory for now.

Everything the viewer and the AR demo read from the GPU volume goes through these two functions,
so that zero-copy interop (VK_KHR_external_memory + GL_EXT_memory_object) can replace them without
touching the callers. Both must run on the thread that owns the fusion's Vulkan work.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..camera import Intrinsics
from ..maps import TSDFMap
from .camera import ViewCamera


def model_view_images(volume: TSDFMap, camera: ViewCamera, mode: str = "shaded",
                      light_dir: Optional[tuple] = None) -> tuple[np.ndarray, np.ndarray]:
    """The fused model seen by `camera` -> (rgb, depth).

    rgb: (H, W, 3) uint8, row 0 = top, black where no surface (mode "shaded" | "normals" | "color").
    depth: (H, W) float32 GL window depth of `camera.projection()`, 1.0 where no surface.
    """
    if not isinstance(camera, ViewCamera):
        raise ValueError(f"camera must be a ViewCamera, got {type(camera).__name__}")
    rgb, depth = volume.render(camera.eye_m, camera.target_m, camera.up, camera.fov_y_deg, camera.width,
                               camera.height, camera.near_m, camera.far_m, mode=mode, light_dir=light_dir)
    return np.ascontiguousarray(rgb), np.ascontiguousarray(depth)


def model_surface_maps(volume: TSDFMap, intrinsics: Intrinsics, T_world_cam: np.ndarray,
                       min_depth_m: float = 0.05) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Predicted surface of the model for a pinhole camera -> (vertex, normal, depth_m).

    vertex, normal: (H, W, 3) float32 world metres / unit normals, NaN where no surface;
    depth_m: (H, W) float32 camera z in metres, 0 where no surface.
    """
    return volume.raycast(intrinsics, T_world_cam, min_depth_m=min_depth_m)
