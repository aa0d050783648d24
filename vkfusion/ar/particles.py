"""Balls falling under gravity and bouncing off the fused surface (the KinectFusion AR demo)."""
from __future__ import annotations

import numpy as np

from .field import TSDFField, sample_sdf

GRAVITY_M_S2 = 9.81


class Particles:
    """Spheres of radius_m with positions and velocities (N, 3) in world metres and m/s.

    Collisions with the model push a ball out along the TSDF normal and reflect its normal velocity
    with `restitution`; in contact, tangential velocity loses `friction` of itself per step.
    Balls do not collide with each other.
    """

    def __init__(self, radius_m: float = 0.015, restitution: float = 0.15, friction: float = 0.5) -> None:
        if not radius_m > 0 or not 0 <= restitution <= 1 or not 0 <= friction <= 1:
            raise ValueError(f"need radius_m > 0 and restitution, friction in [0, 1], got {radius_m}, "
                             f"{restitution}, {friction}")
        self.radius_m, self.restitution, self.friction = radius_m, restitution, friction
        self.positions = np.zeros((0, 3))
        self.velocities = np.zeros((0, 3))
        self.colors = np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self.positions)

    def spawn(self, centres_m: np.ndarray, up: np.ndarray, height_m: float = 0.4, jitter_m: float = 0.02,
              seed: int = 0) -> None:
        """Add one ball above each (N, 3) world point, height_m along the unit `up`, at rest."""
        rng = np.random.default_rng(seed)
        centres = np.asarray(centres_m, dtype=np.float64).reshape(-1, 3)
        new = centres + height_m * np.asarray(up) + rng.normal(0, jitter_m, centres.shape)
        self.positions = np.vstack([self.positions, new])
        self.velocities = np.vstack([self.velocities, np.zeros_like(new)])
        self.colors = np.vstack([self.colors, rng.uniform(0.3, 1.0, new.shape)])

    def clear(self) -> None:
        self.__init__(self.radius_m, self.restitution, self.friction)

    def step(self, field: TSDFField, dt_s: float, up: np.ndarray, substeps: int = 4) -> None:
        """Advance by dt_s seconds with gravity along -up (unit world vector)."""
        g = -GRAVITY_M_S2 * np.asarray(up, dtype=np.float64)
        h = dt_s / substeps
        for _ in range(substeps):
            self.velocities += g * h
            self.positions += self.velocities * h
            self._collide(field)
        self._drop_outside(field)

    def drop_below(self, plane, depth_m: float = 0.1) -> None:
        """Forget balls more than depth_m under the support plane (`Plane`): they fell through a
        hole in the fused model into unobserved space, where nothing can hold them."""
        keep = plane.height(self.positions) > -depth_m
        if not np.all(keep):
            self.positions, self.velocities, self.colors = self.positions[keep], self.velocities[keep], self.colors[keep]

    def _drop_outside(self, field: TSDFField) -> None:
        """Forget balls that left the volume (they fell through a hole in the model)."""
        lo = field.origin_m
        hi = lo + np.array(field.sdf_m.shape) * field.voxel_size_m
        keep = np.all((self.positions >= lo) & (self.positions <= hi), axis=1)
        if not np.all(keep):
            self.positions, self.velocities, self.colors = self.positions[keep], self.velocities[keep], self.colors[keep]

    def _collide(self, field: TSDFField) -> None:
        if len(self) == 0:
            return
        dist, normal = sample_sdf(field, self.positions)
        hit = (dist < self.radius_m) & np.any(normal != 0, axis=1)
        if not np.any(hit):
            return
        n = normal[hit]
        self.positions[hit] += (self.radius_m - dist[hit])[:, None] * n
        v = self.velocities[hit]
        vn = np.sum(v * n, axis=1, keepdims=True)
        v_normal = np.where(vn < 0, -self.restitution * vn, vn) * n
        v_tangent = (v - vn * n) * (1 - self.friction)
        self.velocities[hit] = v_normal + v_tangent

    def speeds(self) -> np.ndarray:
        """(N,) m/s."""
        return np.linalg.norm(self.velocities, axis=1)
