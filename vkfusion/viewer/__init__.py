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

from ..config import FusionConfig
from ..loaders.base import DataLoader


def build_viewer(loader: DataLoader, config: FusionConfig, size: tuple = (640, 480), mode: str = "shaded",
                 save_dir: Path = Path("vkfusion-view"), device=None, follow: bool = True):
    """A ViewerScene fusing `loader` with `config`; size: main panel (width, height) in pixels."""
    from ..fusion import KinectFusion
    from .camera import OrbitCamera, first_view_box
    from .scene import ViewerScene
    from .views import ModelViews, ViewState
    from .worker import FusionWorker

    fusion = KinectFusion(loader.intrinsics, config, device)
    # the dense map's box; the sparse map has no block yet: what the first camera can fuse, until
    # ModelViews aims at the map's real bounds after the first frame
    bounds = fusion.volume.bounds_m()
    orbit = OrbitCamera()
    orbit.aim_at(*(bounds if bounds is not None else first_view_box(loader.intrinsics, config.depth_min_m,
                                                                    config.depth_max_m)))
    state = ViewState(size[0], size[1], fusion.volume.has_color, mode, follow, orbit)
    views = ModelViews(state, aimed=bounds is not None)
    worker = FusionWorker(fusion, iter(loader), views.after_frame)
    return ViewerScene(worker, views, save_dir, config.depth_max_m)


__all__ = ["build_viewer"]
