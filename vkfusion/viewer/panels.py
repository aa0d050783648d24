"""Window layout and the 2-D panels: live depth colouring and the status line.

Layout for a main panel of W x H pixels: the model view on the left (W x H), the live depth
(W/2 x H/2) and colour (W/2 x H/2) stacked on the right, a status bar (STATUS_H px) below.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..fusion import TrackingResult

STATUS_H = 18


@dataclass(frozen=True)
class Layout:
    """Pixel rectangles (x, y_top, w, h) of the viewer window for a main panel of width x height."""

    width: int
    height: int

    @property
    def main(self) -> tuple:
        return (0, 0, self.width, self.height)

    @property
    def side(self) -> tuple:
        return (self.width // 2, self.height // 2)

    @property
    def depth(self) -> tuple:
        return (self.width, 0, *self.side)

    @property
    def color(self) -> tuple:
        return (self.width, self.height // 2, *self.side)

    @property
    def status(self) -> tuple:
        return (0, self.height, self.window[0], STATUS_H)

    @property
    def window(self) -> tuple:
        return (self.width + self.width // 2, self.height + STATUS_H)


def colorize_depth(depth_m: np.ndarray, max_m: float = 4.0) -> np.ndarray:
    """(H, W) float32 metres (0 = invalid) -> (H, W, 3) uint8: near warm, far cool, invalid black."""
    t = np.clip(np.nan_to_num(depth_m) / max_m, 0.0, 1.0)
    rgb = np.stack([1.0 - t, 1.0 - np.abs(2 * t - 1.0), t], axis=-1) * 255
    rgb[~(depth_m > 0)] = 0
    return rgb.astype(np.uint8)


def status_text(result: Optional[TrackingResult], fps: float, frames_done: int, mode: str, follow: bool,
                paused: bool, message: str = "") -> str:
    """One status line: fps, frame index, tracking state and health, render mode, camera."""
    cam = "follow" if follow else "free"
    run = "PAUSED" if paused else f"{fps:5.1f} fps"
    if result is None:
        return f"{run} | waiting for the first frame | {mode} | {cam} {message}".rstrip()
    health = (f"inl {result.inlier_ratio:.2f} rms {result.rms_residual_m * 1000:.1f}mm"
              if result.icp_iterations else "")
    state = result.state + (f" ({result.reason})" if result.reason else "")
    return " | ".join(x for x in (run, f"frame {result.frame_index} ({frames_done})", state, health, mode, cam,
                                  message) if x)


def status_image(text: str, width: int, height: int = STATUS_H) -> np.ndarray:
    """(height, width, 3) uint8 image of `text` in light grey on dark grey."""
    img = Image.new("RGB", (int(width), int(height)), (30, 30, 36))
    ImageDraw.Draw(img).text((4, 3), text, fill=(220, 220, 220), font=ImageFont.load_default())
    return np.asarray(img)
