"""Virtual content anchored on the reconstructed surface: where to put it and its geometry."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import trimesh

from .field import TSDFField, on_solid_ground
from .plane import Plane


@dataclass(frozen=True)
class Anchor:
    """A point on the surface: position_m (3,) world metres, up (3,) unit surface normal."""

    position_m: np.ndarray
    up: np.ndarray


def plane_points(plane: Plane, vertex: np.ndarray, tolerance_m: float = 0.01) -> np.ndarray:
    """(N, 3) float64 vertices of the (H, W, 3) map lying on the plane (within tolerance_m)."""
    v = vertex.reshape(-1, 3).astype(np.float64)
    v = v[np.all(np.isfinite(v), axis=1)]
    return v[np.abs(plane.height(v)) < tolerance_m]


def anchor_on_plane(plane: Plane, vertex: np.ndarray, field: Optional[TSDFField] = None) -> Optional[Anchor]:
    """The plane point nearest the inlier centroid (on solid ground when a field is given), or None."""
    pts = plane_points(plane, vertex)
    if field is not None and len(pts):
        pts = pts[on_solid_ground(field, pts, plane.normal, reach_m=0.12)]
    if len(pts) == 0:
        return None
    best = pts[np.argmin(np.linalg.norm(pts - plane.centroid, axis=1))]
    return Anchor(best, plane.normal.copy())


def anchor_at_pixel(vertex: np.ndarray, normal: np.ndarray, u: int, v: int) -> Optional[Anchor]:
    """The surface point seen at pixel (u, v) of the raycast maps, or None where there is none."""
    h, w = vertex.shape[:2]
    if not (0 <= u < w and 0 <= v < h) or not np.all(np.isfinite(vertex[v, u])):
        return None
    n = normal[v, u].astype(np.float64)
    return Anchor(vertex[v, u].astype(np.float64), n / np.linalg.norm(n))


def cube_on(anchor: Anchor, edge_m: float = 0.12) -> trimesh.Trimesh:
    """A cube of edge_m standing on the anchor (bottom face centred on it, aligned to its normal)."""
    up = anchor.up / np.linalg.norm(anchor.up)
    a = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([a, np.cross(up, a), up])
    T[:3, 3] = anchor.position_m + up * edge_m / 2
    return trimesh.creation.box((edge_m,) * 3, transform=T)


def ball_mesh() -> trimesh.Trimesh:
    """Unit-radius icosphere centred at the origin (scaled per instance)."""
    return trimesh.creation.icosphere(subdivisions=2)
