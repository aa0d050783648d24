"""The small camera and the poses the keyframe tests (relocalisation, loop closure candidates) share."""
from __future__ import annotations

import numpy as np

from vkfusion import Intrinsics

INTR = Intrinsics(160, 120, 130.0, 130.0, 79.5, 59.5)


def yaw_pose(t=(0.0, 0.0, 0.0), yaw_deg: float = 0.0) -> np.ndarray:
    """(4, 4) T_world_cam at t, turned yaw_deg about the camera's y axis."""
    a = np.radians(yaw_deg)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]]
    T[:3, 3] = t
    return T
