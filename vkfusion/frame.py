"""One RGB-D measurement as the fusion pipeline sees it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np


@dataclass
class Frame:
    """A depth frame with optional registered colour and ground truth.

    index: position in the source sequence (0-based, before stride/start are applied).
    timestamp_s: capture time in seconds (source clock; frame index / fps where unknown).
    depth_m: (H, W) float32 depth in metres along the optical axis, 0 = invalid.
    color: (H, W, 3) uint8 RGB registered to depth, or None.
    T_world_cam_gt: (4, 4) float64 camera-to-world ground truth (rotation re-orthonormalised by the
        loaders, so it passes the API's rigid-transform check), or None.
    """

    index: int
    timestamp_s: float
    depth_m: np.ndarray
    color: Optional[np.ndarray] = None
    T_world_cam_gt: Optional[np.ndarray] = None
