"""Headless runs: fuse, draw offscreen (EGL) and write one PNG per frame, optionally an MP4.

The MP4 path needs OpenCV (`pip install opencv-python-headless`, in the `viewer` extra).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional

import numpy as np
from PIL import Image

from ..io.files import atomic_output, clear_earlier_outputs, output_folder, record_output
from .gl import offscreen_context
from .renderer import Canvas, Painter


class Mp4Writer:
    """MP4 (mp4v) writer for (H, W, 3) uint8 RGB frames at `fps`."""

    def __init__(self, path: Path, fps: float = 30.0) -> None:
        try:
            import cv2
        except ImportError:
            raise ValueError("--mp4 needs OpenCV: pip install opencv-python-headless "
                             "(or pip install 'vkfusion[viewer]')") from None
        self._cv2, self.path, self.fps, self._writer = cv2, Path(path), fps, None

    def write(self, rgb: np.ndarray) -> None:
        if self._writer is None:
            h, w = rgb.shape[:2]
            self._writer = self._cv2.VideoWriter(str(self.path), self._cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._writer.isOpened():
                raise OSError(f"{self.path}: OpenCV cannot open an MP4 writer")
        self._writer.write(np.ascontiguousarray(rgb[..., ::-1]))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()


def run_headless(scene, save_dir: Optional[Path], mp4: bool = False,
                 on_image: Optional[Callable[[int, np.ndarray], None]] = None,
                 should_stop: Callable[[], bool] = lambda: False) -> list[Path]:
    """Fuse every frame of the scene's worker, draw it offscreen, save frame_NNNNN.png in save_dir.

    on_image(i, rgb) is called with each drawn (H, W, 3) uint8 image. should_stop: checked before
    each frame (a signal asked to stop). Returns the written paths (PNGs, then view.mp4 when mp4).
    """
    if mp4 and save_dir is None:
        raise ValueError("--mp4 needs --save DIR")
    if save_dir is not None:
        output_folder(save_dir)
        clear_earlier_outputs(save_dir, ("mesh.ply", "trajectory.txt", "view.mp4"))  # no stale frames stay
    writer = Mp4Writer(save_dir / "view.mp4") if mp4 else None
    ctx = offscreen_context()
    painter, canvas = Painter(ctx), Canvas(ctx, *scene.window_size)
    paths: list[Path] = []
    try:
        i = 0
        while not should_stop() and scene.worker.step_once():
            scene.worker.run_tasks()
            scene.draw(canvas, painter, scene.worker.latest())
            rgb = canvas.read()
            if on_image is not None:
                on_image(i, rgb)
            if save_dir is not None:
                paths.append(save_dir / f"frame_{i:05d}.png")
                with atomic_output(paths[-1]) as tmp:
                    Image.fromarray(rgb).save(tmp)
                record_output(paths[-1])
            if writer is not None:
                writer.write(rgb)
            i += 1
    finally:
        if writer is not None:
            writer.close()
        ctx.release()
    return paths + ([writer.path] if writer is not None else [])
