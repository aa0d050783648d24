"""Is anything cut off? The share of measured depth points that the fused mesh reaches.

Every valid depth point of a frame, placed in the world with the frame's estimated pose, should
lie near the output mesh; points the map never held (outside a dense box, say) do not.
"""
from __future__ import annotations

import numpy as np

from ..camera import Intrinsics


def frame_points(depth_m: np.ndarray, intr: Intrinsics, T_world_cam: np.ndarray, depth_min_m: float,
                 depth_max_m: float, step: int = 2) -> np.ndarray:
    """(N, 3) world points of every `step`-th pixel with depth in [depth_min_m, depth_max_m]."""
    d = np.asarray(depth_m, np.float64)[::step, ::step]
    v, u = np.mgrid[0:d.shape[0], 0:d.shape[1]] * step
    ok = np.isfinite(d) & (d >= depth_min_m) & (d <= depth_max_m) & (d > 0)
    z = d[ok]
    p = np.stack([(u[ok] - intr.cx) * z / intr.fx, (v[ok] - intr.cy) * z / intr.fy, z], axis=1)
    T = np.asarray(T_world_cam, np.float64)
    return p @ T[:3, :3].T + T[:3, 3]


def fraction_near_mesh(points_m: np.ndarray, mesh, tolerance_m: float) -> float:
    """Share of points within tolerance_m of the mesh's surface (vertices and points sampled on its
    faces every tolerance_m / 2 or so), NaN when there are no points; 0 for an empty mesh."""
    from scipy.spatial import cKDTree

    points_m = np.asarray(points_m, np.float64).reshape(-1, 3)
    if len(points_m) == 0:
        return float("nan")
    if len(mesh.vertices) == 0:
        return 0.0
    surface = [np.asarray(mesh.vertices)]
    if len(mesh.faces):
        import trimesh

        n = int(min(5e6, max(1e4, 4 * mesh.area / (0.5 * tolerance_m) ** 2)))
        surface.append(trimesh.sample.sample_surface(mesh, n, seed=0)[0])
    distance, _ = cKDTree(np.concatenate(surface)).query(points_m, distance_upper_bound=tolerance_m)
    return float(np.mean(distance <= tolerance_m))
