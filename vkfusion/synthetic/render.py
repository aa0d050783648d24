"""Exact pinhole rendering of a RoomScene: depth, albedo, normals and incidence angle.

Rays are cast through pixel centres (u, v) with camera-frame direction ((u - cx)/fx, (v - cy)/fy, 1),
so the ray parameter of a hit is its depth z along the optical axis. Hits are analytic for planes,
spheres, boxes and cylinders and sphere traced (to 1e-5 m, then Newton refined) for rounded boxes
and tori; depth is exact to well under 1e-6 m. The room is closed, so every pixel is valid.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Optional

import numpy as np

from ..camera import Intrinsics
from ..se3 import check_rigid, inverse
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
def ray_lengths(intrinsics: Intrinsics) -> np.ndarray:
    """(H*W,) float64 lengths of the z = 1 camera rays, row-major: distance = depth * length."""
    rays = camera_rays(intrinsics)
    return np.sqrt(rays[:, 0] ** 2 + rays[:, 1] ** 2 + 1.0)


def render(scene: RoomScene, intrinsics: Intrinsics, T_world_cam: np.ndarray) -> Render:
    """Render `scene` from camera-to-world pose T_world_cam (4, 4), camera x right, y down, z forward.

    Raises ValueError if the pose is not rigid or the camera centre is not in free space.
    """
    T = check_rigid("T_world_cam", T_world_cam)
    if scene.sdf(T[:3, 3]) <= 0.0:
        raise ValueError(f"camera centre {T[:3, 3].tolist()} is not in free space")
    R, origin = T[:3, :3], T[:3, 3]
    rays = camera_rays(intrinsics)
    rays_world = np.einsum("ij,nj->ni", R, rays)
    subsets = [screen_candidates(intrinsics, T, p.center_m, p.bound_radius_m) for p in scene.primitives]
    depth, label = scene.intersect(origin, rays_world, subsets)
    normal, color = _shade(scene, origin + depth[:, None] * rays_world, label, R)
    dot = normal[:, 0] * rays[:, 0] + normal[:, 1] * rays[:, 1] + normal[:, 2]
    cos = np.minimum(np.abs(dot) / ray_lengths(intrinsics), 1.0)
    shape = (intrinsics.height, intrinsics.width)
    return Render(depth_m=depth.reshape(shape), color=color.reshape(shape + (3,)),
                  normal_cam=normal.reshape(shape + (3,)),
                  cos_incidence=cos.astype(np.float32).reshape(shape), label=label.reshape(shape))


def _shade(scene: RoomScene, points: np.ndarray, label: np.ndarray, R: np.ndarray):
    """Camera-frame normals (N, 3) float32 and albedo (N, 3) uint8 of labelled world points (N, 3)."""
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(len(scene.primitives) + 1))
    normal = np.empty(points.shape, dtype=np.float32)
    color = np.empty(points.shape, dtype=np.uint8)
    for k, prim in enumerate(scene.primitives):
        idx = order[bounds[k]:bounds[k + 1]]
        for i in range(0, len(idx), CHUNK_RAYS):
            sub = idx[i:i + CHUNK_RAYS]
            p = points[sub]
            normal[sub] = np.einsum("ji,nj->ni", R, prim.normal(p))
            color[sub] = prim.color(p)
    return normal, color


def screen_candidates(intrinsics: Intrinsics, T_world_cam: np.ndarray, center_m: np.ndarray,
                      radius_m: float) -> Optional[np.ndarray]:
    """Row-major pixel indices whose rays may hit the sphere (center_m, radius_m), or None (= all).

    Uses the exact image-plane extent of the sphere's projection on each camera axis, widened by
    one pixel; None when the camera is within the sphere or the sphere reaches behind it.
    """
    if not np.isfinite(radius_m):
        return None
    c = inverse(T_world_cam)[:3, :3] @ (center_m - T_world_cam[:3, 3])
    lo_hi = []
    for axis, f, pp, size in ((0, intrinsics.fx, intrinsics.cx, intrinsics.width),
                              (1, intrinsics.fy, intrinsics.cy, intrinsics.height)):
        dist = np.hypot(c[axis], c[2])
        if dist <= radius_m * 1.001:
            return None
        half = np.arcsin(radius_m / dist)
        mid = np.arctan2(c[axis], c[2])
        if abs(mid) + half >= np.pi / 2 - 1e-3:
            return None
        ends = np.sort(f * np.tan([mid - half, mid + half]) + pp)
        lo = int(np.clip(np.floor(ends[0]) - 1, 0, size))
        hi = int(np.clip(np.ceil(ends[1]) + 2, 0, size))
        lo_hi.append((lo, hi))
    (u0, u1), (v0, v1) = lo_hi
    return np.add.outer(np.arange(v0, v1) * intrinsics.width, np.arange(u0, u1)).ravel()
