"""Exact pinhole rendering of a RoomScene: depth, albedo, normals and incidence angle.

Rays are cast through pixel centres (u, v) with camera-frame direction ((u - cx)/fx, (v - cy)/fy, 1),
so the ray parameter of a hit is its depth z along the optical axis. Hits are analytic for planes,
spheres, boxes and cylinders and sphere traced (to 1e-5 m, then Newton refined) for rounded boxes
and tori; depth is exact to well under 1e-6 m. The room is closed, so every pixel is valid.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..camera import Intrinsics
from ..se3 import check_rigid
from .scene import RoomScene


CHUNK_RAYS = 16384


@dataclass(frozen=True)
class Render:
    """One clean rendered view, all arrays (H, W, ...), no invalid pixels.

    depth_m: (H, W) float64 depth along the optical axis in metres (> 0).
    color: (H, W, 3) uint8 unlit RGB albedo.
    normal_cam: (H, W, 3) float32 unit surface normal in the camera frame, facing the camera.
    cos_incidence: (H, W) float32 |cos| of the angle between normal and viewing ray, in [0, 1].
    label: (H, W) int16 index into `scene.primitives` of the surface seen.
    """

    depth_m: np.ndarray
    color: np.ndarray
    normal_cam: np.ndarray
    cos_incidence: np.ndarray
    label: np.ndarray


@lru_cache(maxsize=8)
def camera_rays(intrinsics: Intrinsics) -> np.ndarray:
    """(H*W, 3) float64 read-only camera-frame ray directions with z = 1, row-major pixel order."""
    u, v = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
    rays = np.stack([(u.ravel() - intrinsics.cx) / intrinsics.fx,
                     (v.ravel() - intrinsics.cy) / intrinsics.fy,
                     np.ones(u.size)], axis=1)
    rays.setflags(write=False)
    return rays


@lru_cache(maxsize=8)
def _ray_lengths(intrinsics: Intrinsics) -> np.ndarray:
    rays = camera_rays(intrinsics)
    return np.sqrt(rays[:, 0] ** 2 + rays[:, 1] ** 2 + 1.0)


def render(scene: RoomScene, intrinsics: Intrinsics, T_world_cam: np.ndarray) -> Render:
    """Render `scene` from camera-to-world pose T_world_cam (4, 4), camera x right, y down, z forward.

    Raises ValueError if the pose is not rigid or the camera centre is not in free space.
    """
    T = check_rigid("T_world_cam", T_world_cam)
    if scene.sdf(T[:3, 3]) <= 0.0:
        raise ValueError(f"camera centre {T[:3, 3].tolist()} is not in free space")
    rays = camera_rays(intrinsics)
    n = len(rays)
    depth, label = np.empty(n), np.empty(n, dtype=np.int16)
    color, normal = np.empty((n, 3), dtype=np.uint8), np.empty((n, 3), dtype=np.float32)
    for i in range(0, n, CHUNK_RAYS):
        s = slice(i, i + CHUNK_RAYS)
        depth[s], label[s], normal[s], color[s] = _render_rays(scene, T, rays[s])
    dot = normal[:, 0] * rays[:, 0] + normal[:, 1] * rays[:, 1] + normal[:, 2]
    cos = np.minimum(np.abs(dot) / _ray_lengths(intrinsics), 1.0)
    shape = (intrinsics.height, intrinsics.width)
    return Render(depth_m=depth.reshape(shape), color=color.reshape(shape + (3,)),
                  normal_cam=normal.reshape(shape + (3,)),
                  cos_incidence=cos.astype(np.float32).reshape(shape), label=label.reshape(shape))


def _render_rays(scene: RoomScene, T: np.ndarray, rays_cam: np.ndarray):
    """Depth (M,), label (M,), camera-frame normal (M, 3) and albedo (M, 3) of camera rays (M, 3)."""
    R, origin = T[:3, :3], T[:3, 3]
    rays_world = rays_cam @ R.T
    depth, label = scene.intersect(origin, rays_world)
    points = origin + depth[:, None] * rays_world
    normal_world = np.empty_like(points)
    color = np.empty(points.shape, dtype=np.uint8)
    for k in np.unique(label):
        sel = label == k
        prim = scene.primitives[k]
        normal_world[sel] = prim.normal(points[sel])
        color[sel] = prim.color(points[sel])
    return depth, label, normal_world @ R, color
