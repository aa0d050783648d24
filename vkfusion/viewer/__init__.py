"""`vkfusion view`: the desktop fusion viewer (glfw + moderngl), windowed or headless.

OpenGL requirements: an OpenGL 3.3 core profile context (GLSL 330) and nothing else - no
extensions. Windowed runs need glfw and a display (X11/Wayland); headless runs (`--headless`)
need EGL (e.g. Mesa llvmpipe: `moderngl.create_standalone_context(backend="egl")`). When neither
can be had the CLI prints one line and exits with status 2.

Pieces: `worker` (fusion thread, latest snapshot under a lock), `handoff` (the Vulkan -> GL image
hand-off, host memory for now), `views` (what the worker renders), `renderer` (GL drawing),
`overlays` (trajectories, frustum), `panels` (layout, live depth, status line), `input` (keys and
mouse), `app` (windowed loop), `headless` (offscreen PNG/MP4 runs), `scene` (the viewer itself).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from ..config import FusionConfig
from ..loaders.base import DataLoader


def build_viewer(loader: DataLoader, config: FusionConfig, size: tuple = (640, 480), mode: str = "shaded",
                 save_dir: Path = Path("vkfusion-view"), device=None, follow: bool = True):
    """A ViewerScene fusing `loader` with `config`; size: main panel (width, height) in pixels."""
    from ..fusion import KinectFusion
    from .camera import OrbitCamera
    from .scene import ViewerScene
    from .views import ModelViews, ViewState
    from .worker import FusionWorker

    fusion = KinectFusion(loader.intrinsics, config, device)
    bounds = fusion.volume.bounds_m()  # the dense box; None for the (empty) sparse map
    lo, hi = bounds if bounds is not None else (np.array([-1.5, -1.5, 0.0]), np.array([1.5, 1.5, 3.0]))
    orbit = OrbitCamera(target_m=tuple((lo + hi) / 2), distance_m=1.2 * float(np.max(hi - lo)))
    state = ViewState(size[0], size[1], fusion.volume.has_color, mode, follow, orbit)
    views = ModelViews(state)
    worker = FusionWorker(fusion, iter(loader), views.after_frame)
    return ViewerScene(worker, views, save_dir, config.depth_max_m)


__all__ = ["build_viewer"]
