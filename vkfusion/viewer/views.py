"""What the viewer shows of the model: the state the GL thread edits and the worker renders.

ViewState is written by the GL thread (render mode, follow/free camera, orbit camera) and read by
the worker, which renders the main panel's model image after every frame and whenever the state
changes (`ModelViews.render`, posted as a task).
"""
from __future__ import annotations

import threading
from typing import Optional

import numpy as np

from ..frame import Frame
from ..fusion import KinectFusion, TrackingResult
from ..se3 import inverse
from ..maps.base import RENDER_MODES
from .camera import OrbitCamera, ViewCamera, tracked_camera
from .handoff import model_view_images


class ViewState:
    """Render mode (one of `modes`), follow (tracked camera) or free (orbit) camera, panel size."""

    def __init__(self, width: int, height: int, has_color: bool, mode: str = "shaded", follow: bool = True,
                 orbit: Optional[OrbitCamera] = None) -> None:
        self.modes = RENDER_MODES if has_color else tuple(m for m in RENDER_MODES if m != "color")
        if mode not in self.modes:
            raise ValueError(f"render mode must be one of {self.modes}, got {mode!r}")
        self.width, self.height = int(width), int(height)
        self.mode, self.follow = mode, follow
        self.orbit = orbit or OrbitCamera()
        self._lock = threading.Lock()

    def cycle_mode(self) -> str:
        with self._lock:
            self.mode = self.modes[(self.modes.index(self.mode) + 1) % len(self.modes)]
            return self.mode

    def toggle_follow(self) -> bool:
        with self._lock:
            self.follow = not self.follow
            return self.follow

    def aim_orbit(self, lo_m, hi_m) -> None:
        """Point the free camera at the box lo_m..hi_m (OrbitCamera.aim_at)."""
        with self._lock:
            self.orbit.aim_at(lo_m, hi_m)

    def request(self) -> tuple[str, bool, ViewCamera]:
        """(mode, follow, free camera) as one consistent copy."""
        with self._lock:
            return self.mode, self.follow, self.orbit.camera(self.width, self.height)


class ModelViews:
    """Worker-side: renders the model for the main panel and keeps the trajectories."""

    def __init__(self, state: ViewState, aimed: bool = False) -> None:
        """aimed: the free camera already looks at the map's bounds (a dense box); otherwise it is
        aimed at them after the first frame that leaves the map any (the sparse map)."""
        self.state = state
        self.aimed = aimed
        self.pose: Optional[np.ndarray] = None
        self.reset_paths()

    def reset_paths(self) -> None:
        self.path: list[np.ndarray] = []
        self.gt_path: list[np.ndarray] = []
        self._gt0: Optional[np.ndarray] = None

    def after_frame(self, fusion: KinectFusion, frame: Frame, result: TrackingResult) -> dict:
        """Worker hook: record the poses, aim the free camera at the map once it has bounds, render
        the main panel."""
        if not self.aimed:
            bounds = fusion.volume.bounds_m()
            if bounds is not None:
                self.state.aim_orbit(*bounds)
                self.aimed = True
        self.pose = result.T_world_cam
        self.path.append(result.T_world_cam[:3, 3].copy())
        if frame.T_world_cam_gt is not None:
            if self._gt0 is None or len(self.path) == 1:
                self._gt0 = inverse(frame.T_world_cam_gt)
            self.gt_path.append((self._gt0 @ frame.T_world_cam_gt)[:3, 3])
        return self.render(fusion)

    def camera(self, fusion: KinectFusion) -> tuple[str, ViewCamera]:
        mode, follow, free = self.state.request()
        if follow and self.pose is not None:
            return mode, tracked_camera(fusion.intrinsics, self.pose, self.state.width, self.state.height)
        return mode, free

    def render(self, fusion: KinectFusion) -> dict:
        """Payload entries: model = (rgb, gl_depth, camera, mode), path, gt_path ((N, 3) metres), pose."""
        mode, cam = self.camera(fusion)
        rgb, depth = model_view_images(fusion.volume, cam, mode)
        gt = np.array(self.gt_path) if self.gt_path else None
        return {"model": (rgb, depth, cam, mode), "path": np.array(self.path), "gt_path": gt, "pose": self.pose}

    def reset(self, fusion: KinectFusion) -> dict:
        """Task: empty the volume and forget the trajectory."""
        fusion.reset()
        self.aimed = fusion.volume.bounds_m() is not None  # the sparse map is empty again: aim after a frame
        self.pose = None
        self.reset_paths()
        return self.render(fusion)
