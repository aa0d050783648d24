"""Tracking health: decides whether an ICP result is trustworthy enough to integrate."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..config import HealthThresholds


def rotation_angle_deg(R: np.ndarray) -> float:
    """Angle of a rotation matrix in degrees."""
    c = (np.trace(R) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def rotation_angles_deg(R: np.ndarray) -> np.ndarray:
    """(K,) angles in degrees of (K, 3, 3) rotation matrices."""
    return np.degrees(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)))


def assess(result, T_previous: np.ndarray, thresholds: HealthThresholds, frames_since_good: int = 1) -> Optional[str]:
    """None when `result` (an IcpResult) passes every test, else the reason it is lost.

    The step limits grow with the number of frames since the last good one, so a re-acquisition
    after a burst of lost frames may move the camera farther.
    """
    T = result.T_world_cam
    if result.singular:
        return "singular solve"
    if not np.all(np.isfinite(T)):
        return "non-finite pose"
    if result.inliers < thresholds.min_inliers:
        return f"too few inliers ({result.inliers} < {thresholds.min_inliers})"
    if result.inlier_ratio < thresholds.min_inlier_ratio:
        return f"inlier ratio {result.inlier_ratio:.2f} < {thresholds.min_inlier_ratio}"
    if result.rms_residual_m > thresholds.max_rms_residual_m:
        return f"residual {result.rms_residual_m * 1000:.1f} mm > {thresholds.max_rms_residual_m * 1000:.1f} mm"
    if result.free_directions > thresholds.max_free_directions:
        return f"unconstrained geometry ({result.free_directions} of 6 directions)"
    step = np.linalg.inv(T_previous) @ T
    scale = max(1, frames_since_good)
    if np.linalg.norm(step[:3, 3]) > thresholds.max_translation_step_m * scale:
        return f"translation jump {np.linalg.norm(step[:3, 3]):.3f} m"
    if rotation_angle_deg(step[:3, :3]) > thresholds.max_rotation_step_deg * scale:
        return f"rotation jump {rotation_angle_deg(step[:3, :3]):.1f} deg"
    return None
