"""ViewerScene: the `vkfusion view` window contents and its reactions to keys and the mouse."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import Intrinsics
from ..fusion import KinectFusion
from .overlays import draw_overlays
from .panels import Layout, colorize_depth, status_image, status_text
from .renderer import Canvas, Painter
from .views import ModelViews, ViewState
from .worker import FusionWorker, Snapshot


def save_outputs(fusion: KinectFusion, out_dir: Path) -> dict:
    """Task: write trajectory.txt (TUM, camera-to-world) and mesh.ply to out_dir.

    Returns {"message": ...} saying what was written (a build without marching cubes writes the
    trajectory only and says so).
    """
    from ..io.mesh import save_mesh
    from ..io.trajectory import write_tum

    if not fusion.trajectory:
        return {"message": "nothing to save yet"}
    out_dir.mkdir(parents=True, exist_ok=True)
    stamps, poses = zip(*fusion.trajectory)
    write_tum(out_dir / "trajectory.txt", stamps, np.asarray(poses))
    try:
        mesh = fusion.extract_mesh()
    except ImportError as exc:
        return {"message": f"saved {out_dir / 'trajectory.txt'}; no mesh: {exc}"}
    save_mesh(mesh, out_dir / "mesh.ply")
    return {"message": f"saved {out_dir / 'mesh.ply'} and trajectory.txt"}


def _blank(shape) -> np.ndarray:
    return np.zeros((shape[1], shape[0], 3), np.uint8)


class ViewerScene:
    """The fusion viewer: model view (follow or orbit camera) with trajectories, live inputs, status."""

    title = "vkfusion view"

    def __init__(self, worker: FusionWorker, views: ModelViews, save_dir: Path, depth_max_m: float) -> None:
        self.worker, self.views, self.state = worker, views, views.state
        self.layout = Layout(self.state.width, self.state.height)
        self.save_dir, self.depth_max_m = Path(save_dir), depth_max_m

    @property
    def window_size(self) -> tuple:
        return self.layout.window

    @property
    def intrinsics(self) -> Intrinsics:
        return self.worker.fusion.intrinsics

    # -- input -------------------------------------------------------------------------------
    def handle(self, action: str) -> None:
        """Scene actions: reset, mode, save, camera (pause/step/quit are the app's)."""
        if action == "reset":
            self.worker.post(self.views.reset)
        elif action == "mode":
            self.state.cycle_mode()
            self._rerender()
        elif action == "save":
            self.worker.post(lambda fusion: save_outputs(fusion, self.save_dir))
        elif action == "camera":
            self.state.toggle_follow()
            self._rerender()

    def _rerender(self) -> None:
        self.worker.post(self.views.render)

    def on_drag(self, dx: float, dy: float) -> None:
        if not self.state.follow:
            self.state.orbit.drag(dx, dy)
            self._rerender()

    def on_scroll(self, steps: float) -> None:
        if not self.state.follow:
            self.state.orbit.scroll(steps)
            self._rerender()

    def on_click(self, x: float, y: float) -> None:
        """Clicks have no meaning in the viewer."""

    # -- drawing -----------------------------------------------------------------------------
    def draw(self, canvas: Canvas, painter: Painter, snap: Snapshot) -> None:
        lay, p = self.layout, snap.payload
        canvas.begin()
        if "model" in p:
            rgb, depth, cam, _ = p["model"]
            canvas.viewport(lay.main)
            painter.image(rgb, depth)
            draw_overlays(painter, cam.view_projection(), p.get("path"), p.get("gt_path"), self.intrinsics,
                          p.get("pose"), frustum=not self.state.follow)
        frame = snap.frame
        canvas.viewport(lay.depth)
        painter.image(colorize_depth(frame.depth_m, self.depth_max_m) if frame is not None else _blank(lay.side))
        canvas.viewport(lay.color)
        color = frame.color if frame is not None and frame.color is not None else _blank(lay.side)
        painter.image(color)
        text = status_text(snap.result, snap.fps, snap.frames_done, self.state.mode, self.state.follow,
                           self.worker.paused, p.get("message", "") or (snap.error or ""))
        canvas.viewport(lay.status)
        painter.image(status_image(text, lay.status[2]))
