"""Composite virtual objects over the live colour image, occluded by the fused model.

The model's raycast camera-z depth is converted to GL window depth of the pinhole projection of
the depth camera and written into the depth buffer together with the colour image; virtual
objects are then drawn with the depth test on, so fused geometry in front of them hides them.
"""
from __future__ import annotations

from typing import Optional

import numpy as np
import trimesh

from ..camera import Intrinsics
from ..se3 import inverse
from ..viewer.camera import pinhole_projection, window_depth
from ..viewer.renderer import Painter

ANCHOR_RGB = (0.95, 0.2, 0.85)


def flat_geometry(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (3F, 3), normals (3F, 3), faces (F, 3)) with one normal per face (flat shading)."""
    v = mesh.vertices[mesh.faces].reshape(-1, 3)
    n = np.repeat(mesh.face_normals, 3, axis=0)
    return v, n, np.arange(len(v)).reshape(-1, 3)


class ARCompositor:
    """Draws the AR image of a pinhole camera `intrinsics`; clip distances near_m / far_m in metres."""

    def __init__(self, intrinsics: Intrinsics, ball: trimesh.Trimesh, near_m: float = 0.05, far_m: float = 12.0):
        self.intrinsics, self.near_m, self.far_m = intrinsics, near_m, far_m
        self._projection = pinhole_projection(intrinsics, near_m, far_m)
        self._ball = flat_geometry(ball)

    def mvp(self, T_world_cam: np.ndarray) -> np.ndarray:
        """(4, 4) world -> clip for the camera at T_world_cam."""
        return self._projection @ inverse(np.asarray(T_world_cam, dtype=np.float64))

    def draw(self, painter: Painter, background: np.ndarray, model_depth_m: np.ndarray, T_world_cam: np.ndarray,
             anchor_mesh: Optional[trimesh.Trimesh] = None, balls: Optional[np.ndarray] = None,
             ball_colors: Optional[np.ndarray] = None, ball_radius_m: float = 0.015) -> None:
        """Into the current viewport (the image's size): background (H, W, 3) uint8 with the
        model's depth ((H, W) float32 camera z metres, 0 = none), then the anchored mesh and the
        balls ((N, 3) world metres, colours (N, 3) in [0, 1]) depth-tested against it."""
        self.intrinsics.check_image("model_depth_m", model_depth_m)
        painter.image(background, window_depth(model_depth_m, self.near_m, self.far_m))
        mvp = self.mvp(T_world_cam)
        light = T_world_cam[:3, :3] @ np.array([0.3, -0.6, -1.0])
        if anchor_mesh is not None:
            v, n, f = flat_geometry(anchor_mesh)
            painter.meshes(v, n, f, np.array([[0.0, 0.0, 0.0, 1.0]]), np.array([ANCHOR_RGB]), mvp, light)
        if balls is not None and len(balls):
            inst = np.column_stack([balls, np.full(len(balls), ball_radius_m)])
            colors = ball_colors if ball_colors is not None else np.ones((len(balls), 3))
            painter.meshes(*self._ball, inst, colors, mvp, light)
