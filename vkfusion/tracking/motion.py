"""What the camera did lately: the yardstick of a hand-held camera's next step.

`RecentMotion` keeps the steps of the last tracked frames (per source frame, so a sequence read
with --stride K is measured as the camera moved) and their ICP inlier ratios. A step beyond
`plausible_step` (plausible_step_factor times the largest step of the last plausible_window_s,
plus a floor) or an inlier ratio below doubt_inlier_share of the recent median is not taken
silently: vkfusion.tracking.tracker checks it with the features or a second ICP start.
"""
from __future__ import annotations

from collections import deque
from typing import NamedTuple, Optional

import numpy as np

from ..config import HealthThresholds
from .health import rotation_angle_deg


def pose_distance(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """(metres, degrees) between two (4, 4) poses: camera centres and orientations."""
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), rotation_angle_deg(A[:3, :3].T @ B[:3, :3])


def constrained_distance(a, T_b: np.ndarray) -> tuple[float, float]:
    """(metres, degrees) from IcpResult a's pose to T_b along the directions a's geometry
    constrained: the difference as a small twist about a's rotation centre, in a's unit-free
    coordinates (rotation times its length_scale_m), with a's weak directions projected out. Two
    ICP starts may end apart along a corridor's axis and still agree everywhere else."""
    from scipy.spatial.transform import Rotation

    c = a.centre_w
    M = np.linalg.inv(a.T_world_cam) @ T_b  # only its rotation and the centre's shift are used
    w = a.T_world_cam[:3, :3] @ Rotation.from_matrix(M[:3, :3]).as_rotvec()  # world-frame rotation vector
    v = (T_b[:3, 3] - c) - Rotation.from_rotvec(w).apply(a.T_world_cam[:3, 3] - c)
    weak = np.asarray(a.weak_directions, np.float64)
    L = a.length_scale_m if np.isfinite(a.length_scale_m) and a.length_scale_m > 0 else 1.0
    u = np.concatenate([w * L, v])
    if len(weak):
        u = u - weak.T @ (weak @ u)
    return float(np.linalg.norm(u[3:])), float(np.degrees(np.linalg.norm(u[:3]) / L))


class Doubt(NamedTuple):
    """Why a healthy ICP result was not taken as it was: kind "features" (it disagrees with the
    feature fit), "inliers" (its inlier ratio fell) or "step" (beyond the recent motion); text for
    the frame log."""

    kind: str
    text: str


class RecentMotion:
    """Steps (m and degrees per source frame) of the tracked frames of the last
    plausible_window_s, and the inlier ratios of the last recent_frames tracked frames."""

    def __init__(self, health: HealthThresholds) -> None:
        self.health = health
        self._steps: deque = deque()  # (timestamp s, m, deg per source frame)
        self._ratios: deque = deque(maxlen=health.recent_frames)

    def clear(self) -> None:
        self._steps.clear()
        self._ratios.clear()

    def add(self, timestamp_s: float, step_m: Optional[float], step_deg: Optional[float],
            inlier_ratio: Optional[float]) -> None:
        """A tracked frame at timestamp_s: its step per source frame (None: no step, the previous
        frame was not tracked) and its inlier ratio (None: not from ICP, e.g. a known pose)."""
        if step_m is not None:
            self._steps.append((timestamp_s, step_m, step_deg))
        while self._steps and self._steps[0][0] < timestamp_s - self.health.plausible_window_s:
            self._steps.popleft()
        if inlier_ratio is not None:
            self._ratios.append(inlier_ratio)

    @property
    def inlier_ratio(self) -> float:
        """The median inlier ratio of the recent tracked frames (0 before any)."""
        return float(np.median(self._ratios)) if self._ratios else 0.0

    def plausible_step(self) -> tuple[float, float]:
        """(metres, degrees) per source frame a step may take unchecked (the floors alone before any step)."""
        h = self.health
        m = max((s[1] for s in self._steps), default=0.0)
        deg = max((s[2] for s in self._steps), default=0.0)
        return h.plausible_step_factor * m + h.plausible_step_floor_m, h.plausible_step_factor * deg + h.plausible_step_floor_deg

    def doubt(self, T_from: np.ndarray, T: np.ndarray, inlier_ratio: float, elapsed: int) -> Optional[Doubt]:
        """Why a step from T_from to T over `elapsed` source frames, with this inlier ratio, is
        doubtful; None when it is not. Steps are measured only once a recent step is known."""
        share = self.health.doubt_inlier_share
        if inlier_ratio < share * self.inlier_ratio:
            return Doubt("inliers", f"inlier ratio {inlier_ratio:.2f} < {share:g} x the recent {self.inlier_ratio:.2f}")
        if not self._steps:  # no recent step to measure it by (the first frames, after a loss)
            return None
        m, deg = pose_distance(T_from, T)
        lim_m, lim_deg = self.plausible_step()
        if m > lim_m * elapsed or deg > lim_deg * elapsed:
            return Doubt("step", f"step {100 * m:.1f} cm, {deg:.1f} deg beyond the recent motion "
                                 f"({100 * lim_m * elapsed:.1f} cm, {lim_deg * elapsed:.1f} deg)")
        return None
