"""Pictures of a mesh's vertices, splatted one pixel each with a depth test (numpy, no GPU).

`vkfusion run` draws render.png by raycasting the map on the device. A streamed sparse map keeps
only the blocks near the camera there (the rest wait in host memory), so that raycast would show
fragments of a house; `splat_picture` draws the written mesh instead, which holds every block.
The camera is the map renderer's graphics look-at camera (vkfusion.maps.base.MapBase.render).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

__all__ = ["splat_picture"]


def _camera(eye_m, target_m, up) -> np.ndarray:
    """(3, 3) rows: right, up, forward (world) of a look-at camera."""
    forward = np.subtract(target_m, eye_m).astype(np.float64)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, np.float64))
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(right, forward), forward])


def splat_picture(points_m: np.ndarray, normals: Optional[np.ndarray], colors: Optional[np.ndarray], eye_m,
                  target_m, up=(0.0, 1.0, 0.0), fov_y_deg: float = 60.0, width: int = 640, height: int = 480,
                  near_m: float = 0.1, far_m: float = 10.0) -> np.ndarray:
    """(height, width, 3) uint8 picture, row 0 = top, black where no point lands.

    points_m: (N, 3) world points; each covers the pixel it projects to, the nearest (eye depth in
    [near_m, far_m]) wins. colors: (N, 3) uint8 drawn as they are, or None: grey shaded by normals
    ((N, 3) unit, either orientation) as the map renderer shades, 0.2 + 0.8 |n . l| with a headlight.
    """
    p = np.asarray(points_m, np.float64).reshape(-1, 3)
    if colors is None and normals is None:
        raise ValueError("splat_picture needs colors or normals")
    R = _camera(eye_m, target_m, up)
    q = (p - np.asarray(eye_m, np.float64)) @ R.T  # x right, y up, z forward
    focal = (height / 2.0) / np.tan(np.radians(fov_y_deg) / 2.0)
    z = q[:, 2]
    ahead = (z >= near_m) & (z <= far_m)
    u = np.floor(width / 2.0 + focal * q[:, 0] / np.where(ahead, z, 1.0)).astype(np.int64)
    v = np.floor(height / 2.0 - focal * q[:, 1] / np.where(ahead, z, 1.0)).astype(np.int64)
    keep = np.flatnonzero(ahead & (u >= 0) & (u < width) & (v >= 0) & (v < height))
    pixel = v[keep] * width + u[keep]
    order = np.lexsort((z[keep], pixel))  # by pixel, nearest first
    first = np.r_[True, pixel[order][1:] != pixel[order][:-1]] if len(order) else np.zeros(0, bool)
    winner, at = keep[order[first]], pixel[order[first]]
    image = np.zeros((height * width, 3), np.uint8)
    if colors is not None:
        image[at] = np.asarray(colors, np.uint8).reshape(-1, 3)[winner]
    else:
        n = np.asarray(normals, np.float64).reshape(-1, 3)[winner]
        light = R[2]  # headlight: along the view direction
        grey = 255.0 * (0.2 + 0.8 * np.abs(n @ light))
        image[at] = np.clip(grey, 0, 255).astype(np.uint8)[:, None]
    return image.reshape(height, width, 3)
