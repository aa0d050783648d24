"""ARScene: the `vkfusion ar` window - the live colour image with occluded virtual content."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..viewer.panels import STATUS_H, colorize_depth, status_image, status_text
from ..viewer.renderer import Canvas, Painter
from ..viewer.scene import save_outputs
from ..viewer.worker import FusionWorker, Snapshot
from .anchor import ball_mesh, cube_on
from .compositor import ARCompositor
from .world import ARWorld

BACKGROUNDS = ("color", "depth")


class ARScene:
    """Keys: p place the anchor on the dominant plane, b drop balls, click: anchor at the clicked
    surface, m colour / depth background, r reset, s save (plus the app's pause/step/quit)."""

    title = "vkfusion ar"

    def __init__(self, worker: FusionWorker, world: ARWorld, save_dir: Path, depth_max_m: float,
                 anchor_edge_m: float = 0.12) -> None:
        self.worker, self.world = worker, world
        self.intrinsics = worker.fusion.intrinsics
        self.compositor = ARCompositor(self.intrinsics, ball_mesh())
        self.save_dir, self.depth_max_m, self.anchor_edge_m = Path(save_dir), depth_max_m, anchor_edge_m
        self.background = "color"

    @property
    def window_size(self) -> tuple:
        return (self.intrinsics.width, self.intrinsics.height + STATUS_H)

    def handle(self, action: str) -> None:
        tasks = {"place": self.world.place, "burst": self.world.burst, "reset": self.world.reset,
                 "save": lambda fusion: save_outputs(fusion, self.save_dir)}
        if action in tasks:
            self.worker.post(tasks[action])
        elif action == "mode":
            self.background = BACKGROUNDS[(BACKGROUNDS.index(self.background) + 1) % len(BACKGROUNDS)]

    def on_click(self, x: float, y: float) -> None:
        self.worker.post(lambda fusion: self.world.place_at(int(x), int(y)))

    def on_drag(self, dx: float, dy: float) -> None:
        """The AR view follows the tracked camera; dragging does nothing."""

    def on_scroll(self, steps: float) -> None:
        """The AR view follows the tracked camera; scrolling does nothing."""

    def _background(self, snap: Snapshot) -> np.ndarray:
        frame = snap.frame
        if self.background == "depth" or frame.color is None:
            return colorize_depth(frame.depth_m, self.depth_max_m)
        return frame.color

    def draw(self, canvas: Canvas, painter: Painter, snap: Snapshot) -> None:
        canvas.begin()
        p, w, h = snap.payload, self.intrinsics.width, self.intrinsics.height
        if snap.frame is not None and p.get("pose") is not None:
            canvas.viewport((0, 0, w, h))
            anchor = p.get("anchor")
            self.compositor.draw(painter, self._background(snap), p["depth"], p["pose"],
                                 cube_on(anchor, self.anchor_edge_m) if anchor is not None else None,
                                 p.get("balls"), p.get("ball_colors"), self.world.particles.radius_m)
        text = status_text(snap.result, snap.fps, snap.frames_done, self.background, True, self.worker.paused,
                           p.get("message", "") or (snap.error or ""))
        canvas.viewport((0, h, w, STATUS_H))
        painter.image(status_image(text, w))
