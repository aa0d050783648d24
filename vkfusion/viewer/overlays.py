"""Scene overlays drawn over the model view: trajectories and the current camera frustum."""
from __future__ import annotations

from typing import Optional

import moderngl
import numpy as np

from ..camera import Intrinsics
from .renderer import Painter

PATH_RGB = (1.0, 0.6, 0.1)
GT_RGB = (0.2, 0.9, 0.3)
FRUSTUM_RGB = (0.3, 0.7, 1.0)


def frustum_lines(intr: Intrinsics, T_world_cam: np.ndarray, depth_m: float = 0.25) -> np.ndarray:
    """(16, 3) world points, pairs forming the 8 edges of the camera's viewing pyramid."""
    corners = np.array([[0, 0], [intr.width, 0], [intr.width, intr.height], [0, intr.height]], dtype=np.float64)
    rays = np.column_stack([(corners[:, 0] - intr.cx) / intr.fx, (corners[:, 1] - intr.cy) / intr.fy, np.ones(4)])
    far = (T_world_cam[:3, :3] @ (rays * depth_m).T).T + T_world_cam[:3, 3]
    eye = T_world_cam[:3, 3]
    pairs = [(eye, far[i]) for i in range(4)] + [(far[i], far[(i + 1) % 4]) for i in range(4)]
    return np.array([p for pair in pairs for p in pair])


def draw_overlays(painter: Painter, mvp: np.ndarray, path: Optional[np.ndarray], gt_path: Optional[np.ndarray],
                  intr: Intrinsics, pose: Optional[np.ndarray], frustum: bool) -> None:
    """Estimated path (orange), ground truth (green) and, in the free view, the camera frustum (blue)."""
    if gt_path is not None:
        painter.lines(gt_path, mvp, GT_RGB)
    if path is not None:
        painter.lines(path, mvp, PATH_RGB)
    if frustum and pose is not None:
        painter.lines(frustum_lines(intr, pose), mvp, FRUSTUM_RGB, moderngl.LINES)
