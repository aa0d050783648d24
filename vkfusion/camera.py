"""Pinhole camera intrinsics (vision convention: x right, y down, z forward)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth image.

    width, height: image size in pixels (> 0).
    fx, fy: focal lengths in pixels (finite, non-zero; ICL-NUIM uses a negative fy).
    cx, cy: principal point in pixels, pixel centres at integer coordinates.
    A pixel (u, v) with depth z back-projects to ((u - cx) z / fx, (v - cy) z / fy, z).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value <= 0:
                raise ValueError(f"Intrinsics.{name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("fx", "fy", "cx", "cy"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise ValueError(f"Intrinsics.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        if self.fx == 0.0 or self.fy == 0.0:
            raise ValueError(f"Intrinsics focal lengths must be non-zero, got fx={self.fx}, fy={self.fy}")

    def scaled(self, level: int) -> "Intrinsics":
        """Intrinsics of pyramid level `level` (each level halves the image, floor division)."""
        if level < 0:
            raise ValueError(f"level must be >= 0, got {level}")
        s = 2 ** level
        return Intrinsics(
            width=max(1, self.width // s),
            height=max(1, self.height // s),
            fx=self.fx / s,
            fy=self.fy / s,
            cx=(self.cx + 0.5) / s - 0.5,
            cy=(self.cy + 0.5) / s - 0.5,
        )

    @property
    def K(self) -> np.ndarray:
        """3x3 float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def as_array(self) -> np.ndarray:
        """(fx, fy, cx, cy) as float32, the order the shaders take."""
        return np.array([self.fx, self.fy, self.cx, self.cy], dtype=np.float32)

    def check_depth(self, name: str, depth_m) -> np.ndarray:
        """`depth_m` as a C-contiguous (H, W) float32 array of metres, or ValueError naming `name`.

        The shape must match this camera; values must be finite and >= 0 (0 = invalid).
        """
        if not isinstance(depth_m, np.ndarray) or depth_m.dtype != np.float32 or depth_m.ndim != 2:
            raise ValueError(f"{name} must be an (H, W) float32 array of metres, got "
                             f"{getattr(depth_m, 'dtype', type(depth_m).__name__)} {getattr(depth_m, 'shape', '')}")
        self.check_image(name, depth_m)
        if not np.all(np.isfinite(depth_m)) or np.any(depth_m < 0):
            raise ValueError(f"{name} must be finite and >= 0 (0 = invalid)")
        return np.ascontiguousarray(depth_m)

    def check_image(self, name: str, image: np.ndarray) -> None:
        """Raise ValueError unless `image` has this camera's (height, width) as its first two axes."""
        if image.ndim < 2 or image.shape[:2] != (self.height, self.width):
            raise ValueError(
                f"{name} has shape {image.shape}, expected ({self.height}, {self.width}) to match the intrinsics"
            )
