"""One RGB-D measurement as the fusion pipeline sees it."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

RAW_MAX = 65535  # largest 16-bit depth value


def raw_depth_to_m(depth_raw: np.ndarray, depth_scale: float, depth_raw_max: int = RAW_MAX,
                   depth_range_m: tuple[float, float] = (0.0, math.inf)) -> np.ndarray:
    """(H, W) uint16 raw depth -> (H, W) float32 metres raw / depth_scale (float32 division).

    A pixel is 0 (invalid) where raw is 0 or above depth_raw_max, or where its metres lie outside
    depth_range_m = (min, max).
    """
    depth_m = depth_raw.astype(np.float32) / np.float32(depth_scale)
    lo, hi = depth_range_m
    bad = (depth_raw == 0) | (depth_raw > depth_raw_max) | (depth_m < lo) | (depth_m > hi)
    depth_m[bad] = 0.0
    return depth_m


class Frame:
    """A depth frame with optional registered colour and ground truth.

    index: position in the source sequence (0-based, before stride/start are applied).
    timestamp_s: capture time in seconds (source clock; for data without one, frame number / 30 Hz,
        vkfusion.io.trajectory.frame_time_s).
    depth_m: (H, W) float32 depth in metres along the optical axis, 0 = invalid.
    color: (H, W, 3) uint8 RGB registered to depth, or None. color_registered: False when the
        colour comes from another camera and was loaded anyway (7-Scenes with load_color=True): it
        is then fused as texture but not used for tracking (ICP's photometric term).
    T_world_cam_gt: (4, 4) float64 camera-to-world ground truth (rotation re-orthonormalised by the
        loaders, so it passes the API's rigid-transform check), or None.

    Frames read from 16-bit depth images carry the image itself instead of metres: depth_raw
    ((H, W) uint16 sensor units), depth_scale (units per metre), depth_raw_max (largest valid raw
    value, e.g. 65534 where 65535 marks "no measurement") and depth_range_m ((min, max) metres the
    loader keeps). depth_m is then computed from them on first access (raw_depth_to_m), and
    KinectFusion uploads the 16-bit image and converts it on the GPU instead.
    """

    __slots__ = ("index", "timestamp_s", "color", "T_world_cam_gt", "depth_raw", "depth_scale", "depth_raw_max",
                 "depth_range_m", "color_registered", "_depth_m")

    def __init__(self, index: int, timestamp_s: float, depth_m: Optional[np.ndarray] = None,
                 color: Optional[np.ndarray] = None, T_world_cam_gt: Optional[np.ndarray] = None, *,
                 depth_raw: Optional[np.ndarray] = None, depth_scale: Optional[float] = None,
                 depth_raw_max: int = RAW_MAX, depth_range_m: tuple[float, float] = (0.0, math.inf),
                 color_registered: bool = True) -> None:
        if depth_m is None and depth_raw is None:
            raise ValueError("a Frame needs depth_m or depth_raw")
        if depth_raw is not None:
            if not isinstance(depth_raw, np.ndarray) or depth_raw.dtype != np.uint16 or depth_raw.ndim != 2:
                raise ValueError(f"depth_raw must be a 2-D uint16 array, got "
                                 f"{getattr(depth_raw, 'dtype', type(depth_raw))} {getattr(depth_raw, 'shape', '')}")
            if depth_scale is None or not (math.isfinite(depth_scale) and depth_scale > 0):
                raise ValueError(f"depth_raw needs a finite depth_scale > 0, got {depth_scale!r}")
        self.index = index
        self.timestamp_s = timestamp_s
        self.color = color
        self.T_world_cam_gt = T_world_cam_gt
        self.depth_raw = depth_raw
        self.depth_scale = None if depth_scale is None else float(depth_scale)
        self.depth_raw_max = int(depth_raw_max)
        self.depth_range_m = (float(depth_range_m[0]), float(depth_range_m[1]))
        self.color_registered = bool(color_registered)
        self._depth_m = depth_m

    def raw_valid_range_m(self) -> tuple[float, float]:
        """(min, max) metres that raw_depth_to_m keeps for depth_raw: depth_range_m with values
        above depth_raw_max excluded (raw values are integers, so those below (depth_raw_max +
        0.5) / depth_scale). Raw 0 gives 0 m, which is invalid anyway."""
        lo, hi = self.depth_range_m
        return lo, min(hi, (self.depth_raw_max + 0.5) / self.depth_scale)

    @property
    def depth_m(self) -> np.ndarray:
        if self._depth_m is None:
            self._depth_m = raw_depth_to_m(self.depth_raw, self.depth_scale, self.depth_raw_max, self.depth_range_m)
        return self._depth_m

    def __repr__(self) -> str:
        shape = (self.depth_raw if self._depth_m is None else self._depth_m).shape
        return (f"Frame(index={self.index}, timestamp_s={self.timestamp_s}, depth {shape[1]}x{shape[0]}"
                f"{' raw' if self.depth_raw is not None else ''}, color={self.color is not None}, "
                f"ground truth={self.T_world_cam_gt is not None})")
