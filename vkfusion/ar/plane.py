"""Dominant-plane detection on the model's predicted surface maps (RANSAC with normal agreement)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np


@dataclass(frozen=True)
class Plane:
    """normal (3,) unit world vector (pointing to the observed side), d metres: normal . x + d = 0.
    centroid (3,) world metres of the inliers; inliers: their number."""

    normal: np.ndarray
    d: float
    centroid: np.ndarray
    inliers: int

    def height(self, points_m: np.ndarray) -> np.ndarray:
        """Signed distance in metres of (..., 3) points above the plane."""
        return np.asarray(points_m) @ self.normal + self.d


def _samples(vertex: np.ndarray, normal: np.ndarray, max_points: int, rng) -> tuple[np.ndarray, np.ndarray]:
    if vertex.shape != normal.shape or vertex.ndim != 3 or vertex.shape[2] != 3:
        raise ValueError(f"vertex and normal maps must both be (H, W, 3), got {vertex.shape} and {normal.shape}")
    v, n = vertex.reshape(-1, 3), normal.reshape(-1, 3)
    ok = np.all(np.isfinite(v), axis=1) & np.all(np.isfinite(n), axis=1)
    v, n = v[ok].astype(np.float64), n[ok].astype(np.float64)
    if len(v) > max_points:
        pick = rng.choice(len(v), max_points, replace=False)
        v, n = v[pick], n[pick]
    return v, n


def _refine(points: np.ndarray, normal_hint: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    centroid = points.mean(axis=0)
    n = np.linalg.svd(points - centroid, full_matrices=False)[2][2]
    n = n if n @ normal_hint >= 0 else -n
    return n, float(-n @ centroid), centroid


def detect_dominant_plane(vertex: np.ndarray, normal: np.ndarray, up_hint=(0.0, -1.0, 0.0),
                          max_tilt_deg: float = 50.0, distance_m: float = 0.02, angle_deg: float = 15.0,
                          iterations: int = 200, min_inliers: int = 200, seed: int = 0) -> Optional[Plane]:
    """The plane with most support whose normal is within max_tilt_deg of up_hint, or None.

    vertex, normal: (H, W, 3) float32 world maps from `raycast` (NaN = no surface). A point is an
    inlier when it lies within distance_m of the plane and its normal within angle_deg of the
    plane normal. The winner is refitted to its inliers by least squares.
    """
    rng = np.random.default_rng(seed)
    up = np.asarray(up_hint, dtype=np.float64)
    up = up / np.linalg.norm(up)
    v, n = _samples(vertex, normal, 4000, rng)
    candidates = np.flatnonzero(n @ up > np.cos(np.radians(max_tilt_deg)))
    if len(candidates) < min_inliers:
        return None
    best, best_count = None, 0
    cos_tol = np.cos(np.radians(angle_deg))
    for i in rng.choice(candidates, min(iterations, len(candidates)), replace=False):
        inl = (np.abs((v - v[i]) @ n[i]) < distance_m) & (n @ n[i] > cos_tol)
        count = int(inl.sum())
        if count > best_count:
            best, best_count = inl, count
    if best_count < min_inliers:
        return None
    nrm, d, centroid = _refine(v[best], up)
    return Plane(nrm, d, centroid, best_count)
