"""ARWorld: the AR demo's state on the fusion thread - plane, anchor, balls - updated per frame."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..frame import Frame
from ..fusion import KinectFusion, TrackingResult
from ..viewer.handoff import model_surface_maps
from .anchor import Anchor, anchor_at_pixel, anchor_on_plane, plane_points
from .field import TSDFField, on_solid_ground
from .particles import Particles
from .plane import Plane, detect_dominant_plane

FIELD_MARGIN_M = 0.6  # the physics field reaches this far beyond the surface in view (balls drop 0.4 m)


class ARWorld:
    """Per-frame AR update (worker thread): raycast the model at the tracked pose, place the anchor
    after `place_after` frames, drop `n_balls` balls then, step the balls by 1 / fps seconds per
    frame against a host copy of the TSDF refreshed every `field_every` frames."""

    def __init__(self, place_after: int = 5, n_balls: int = 200, fps: float = 30.0, field_every: int = 10,
                 seed: int = 0) -> None:
        if place_after < 1 or n_balls < 0 or fps <= 0 or field_every < 1:
            raise ValueError(f"need place_after >= 1, n_balls >= 0, fps > 0, field_every >= 1; got {place_after}, "
                             f"{n_balls}, {fps}, {field_every}")
        self.place_after, self.n_balls, self.fps, self.field_every, self.seed = place_after, n_balls, fps, field_every, seed
        self.particles = Particles()
        self.clear()

    def clear(self) -> None:
        self.plane: Optional[Plane] = None
        self.anchor: Optional[Anchor] = None
        self.field: Optional[TSDFField] = None
        self.frames = 0
        self.maps = None
        self.particles.clear()
        self._field_age = 0

    # -- tasks -------------------------------------------------------------------------------
    def refresh_field(self, fusion: KinectFusion) -> TSDFField:
        """A host copy of the model around what the physics can reach: the surface in view, the
        anchor and the balls, FIELD_MARGIN_M around them (more above, where balls fall from)."""
        pts = [p.reshape(-1, 3) for p in (self.maps[0] if self.maps is not None else np.zeros((0, 3)),
                                          self.particles.positions)]
        if self.anchor is not None:
            pts.append(np.asarray(self.anchor.position_m, np.float64).reshape(1, 3))
        pts = np.concatenate(pts)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) == 0:
            pts = np.zeros((1, 3))
        lo, hi = np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)
        self.field = TSDFField.from_map(fusion.volume, lo - FIELD_MARGIN_M, hi + FIELD_MARGIN_M)
        self._field_age = 0
        return self.field

    def place(self, fusion: KinectFusion) -> dict:
        """Task: anchor on the dominant plane of the current view."""
        if self.maps is None:
            return {"message": "no model yet"}
        vertex, normal, _ = self.maps
        self.plane = detect_dominant_plane(vertex, normal)
        if self.plane is None:
            return {"message": "no dominant plane found"}
        self.anchor = anchor_on_plane(self.plane, vertex, self.refresh_field(fusion))
        return self._payload("anchored on the plane" if self.anchor else "plane found, no room for the anchor")

    def place_at(self, u: int, v: int) -> dict:
        """Task: anchor at the surface seen at image pixel (u, v)."""
        if self.maps is not None:
            self.anchor = anchor_at_pixel(self.maps[0], self.maps[1], u, v) or self.anchor
        return self._payload("anchored at the click")

    def burst(self, fusion: KinectFusion) -> dict:
        """Task: drop n_balls balls from 0.4 m above free spots of the plane."""
        if self.plane is None or self.maps is None:
            return {"message": "no plane yet (press p)"}
        field = self.refresh_field(fusion)
        pts = plane_points(self.plane, self.maps[0])
        pts = pts[on_solid_ground(field, pts, self.plane.normal)]
        if self.anchor is not None:
            pts = pts[np.linalg.norm(pts - self.anchor.position_m, axis=1) > 0.12]
        if len(pts) == 0:
            return {"message": "no free floor for balls"}
        rng = np.random.default_rng([self.seed, self.frames])
        pick = pts[rng.choice(len(pts), min(self.n_balls, len(pts)), replace=False)]
        self.particles.spawn(pick, self.plane.normal, seed=self.seed + self.frames)
        return self._payload(f"{len(pick)} balls dropped")

    def reset(self, fusion: KinectFusion) -> dict:
        fusion.reset()
        self.clear()
        return {"message": "volume reset", "anchor": None, "balls": np.zeros((0, 3)), "pose": None}

    # -- per frame ---------------------------------------------------------------------------
    def after_frame(self, fusion: KinectFusion, frame: Frame, result: TrackingResult) -> dict:
        """Worker hook: model maps at the tracked pose, automatic placement, physics."""
        self.frames += 1
        self.maps = model_surface_maps(fusion.volume, fusion.intrinsics, result.T_world_cam)
        out: dict = {}
        if self.frames == self.place_after:
            out.update(self.place(fusion))
            if self.n_balls:
                out.update(self.burst(fusion))
        if len(self.particles) and self.plane is not None:
            self._field_age += 1
            field = self.refresh_field(fusion) if self._field_age >= self.field_every else self.field
            self.step_physics(field)
        return {**self._payload(), **out, "pose": result.T_world_cam, "depth": self.maps[2]}

    def step_physics(self, field: TSDFField) -> None:
        """One frame of ball physics against `field`, gravity opposite the support plane's normal."""
        self.particles.step(field, 1.0 / self.fps, self.plane.normal)
        self.particles.drop_below(self.plane)

    def _payload(self, message: Optional[str] = None) -> dict:
        out = {"anchor": self.anchor, "balls": self.particles.positions.copy(),
               "ball_colors": self.particles.colors.copy()}
        if message is not None:
            out["message"] = message
        return out
