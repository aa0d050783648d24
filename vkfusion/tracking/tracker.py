"""Pose estimation's decisions (KinectFusion §3.5 and what a hand-held camera needs beyond it).

`Tracker.estimate` is the paper's "track" step for one frame: ICP of the live maps against the
tracking reference from the motion prior; after lost frames, re-acquisition from the last good
pose with widened thresholds and relocalisation from the keyframes. Each result is judged by
`health.assess`. Directions the geometry leaves unconstrained stay at the motion prior
(vkfusion.tracking.degeneracy, inside ICP) and the frame is reported "degenerate".
`Tracker.accept` takes the pose the frame was fused at and updates the prior.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable, Optional

import numpy as np

from ..config import FusionConfig
from ..icp import ICP, IcpResult
from .health import assess
from .relocalisation import KeyframeDatabase


@dataclass
class Estimate:
    """One frame's tracking outcome: the ICP result, why the frame is lost (None = tracked), and
    its state ("tracked", "degenerate", "reacquired", "relocalised" or "lost")."""

    icp: IcpResult
    reason: Optional[str]
    state: str


class Tracker:
    """The motion prior and the decisions of pose estimation for `KinectFusion`.

    icp: the ICP; live_maps(): (vertex Buffers, normal Buffers) of the live frame's pyramid;
    model: RaycastTargets of the prediction from the last good pose (frame-to-model); previous:
    (vertex, normal) Buffers of the previous frame's maps (frame-to-frame); predict(targets, T):
    raycasts the map from T into targets and returns GPU ms (for relocalisation candidates);
    candidate_model: RaycastTargets for those raycasts (None without relocalisation).
    """

    def __init__(self, config: FusionConfig, icp: ICP, live_maps: Callable, model, previous,
                 predict: Callable, keyframes: Optional[KeyframeDatabase], candidate_model) -> None:
        self.config = config
        self.icp = icp
        self._live_maps = live_maps
        self._model = model
        self._previous = previous
        self._predict = predict
        self.keyframes = keyframes
        self._candidate_model = candidate_model
        self.reset()

    def reset(self) -> None:
        """Forget the pose, the motion and the keyframes."""
        if self.keyframes is not None:
            self.keyframes.reset()
        self.T_good: Optional[np.ndarray] = None  # the last tracked pose
        self.velocity = np.eye(4)  # last tracked frame-to-frame motion (T_prev^-1 T), for the ICP start
        self.since_good = 0  # frames since the last tracked one (1: the previous frame was tracked)
        self._last_inlier_ratio = 0.0  # of the last tracked frame, for re-acquisitions
        self.last_icp: Optional[IcpResult] = None  # of the last estimate

    @property
    def has_pose(self) -> bool:
        return self.T_good is not None

    def restore(self, T_world_cam: Optional[np.ndarray], velocity: np.ndarray) -> None:
        """Go on from a saved pose and motion (KinectFusion.load_map)."""
        self.T_good, self.velocity = T_world_cam, velocity
        self.since_good = 1

    # -- the track step ---------------------------------------------------------------------------

    def estimate(self, depth_m: np.ndarray, stage_ms: dict[str, float]) -> Estimate:
        """Track the live frame (its maps are on the GPU; depth_m: its (H, W) metres image, read only
        for relocalisation). After lost frames, re-acquisition from the last good pose and
        relocalisation from the keyframes (its ms in stage_ms["relocalise"]) compete: the passing
        result with the most inliers wins, as a wide search from the last good pose may settle on
        a wrong wall of a room the camera was carried across."""
        est = self._estimate(depth_m, stage_ms)
        self.last_icp = est.icp
        return est

    def _estimate(self, depth_m: np.ndarray, stage_ms: dict[str, float]) -> Estimate:
        if self.since_good == 1:
            icp = self._track(wide=False)
            reason = assess(icp, self.T_good, self.config.health)
            return Estimate(icp, reason, self._state(icp, reason, "tracked"))
        icp, reason = self._reacquire(self.T_good, frames_since=self.since_good)
        found, spent_ms = self._relocalise(depth_m)
        if self.keyframes is not None:
            stage_ms["relocalise"] = spent_ms
        best = max(found, key=lambda r: r.inliers, default=None)
        if best is not None and (reason is not None or best.inliers > icp.inliers):
            return Estimate(best, None, "relocalised")
        return Estimate(icp, reason, "reacquired" if reason is None else "lost")

    @staticmethod
    def _state(icp: IcpResult, reason: Optional[str], tracked: str) -> str:
        if reason is not None:
            return "lost"
        return "degenerate" if icp.degenerate else tracked

    def accept(self, T_world_cam: np.ndarray, state: str, inlier_ratio: float) -> None:
        """The frame was tracked (or given) at T_world_cam: it becomes the last good pose; the motion
        from the previous frame, when that one was tracked too, becomes the prior's velocity."""
        consecutive = self.T_good is not None and self.since_good == 1
        self.velocity = np.linalg.inv(self.T_good) @ T_world_cam if consecutive else np.eye(4)
        self.T_good = T_world_cam
        self.since_good = 1
        if state not in ("initialised", "known"):
            self._last_inlier_ratio = inlier_ratio

    def verify(self, T_key: np.ndarray, maps=None) -> tuple[IcpResult, Optional[str], float]:
        """Loop closure's check of a keyframe: the live frame re-acquired from T_key, as relocalisation
        does, against `maps` ((h, w, 3) world-frame vertices and normals of the ICP's model level,
        NaN invalid: the keyframe's own depth) or, when None, the map raycast from T_key; (ICP
        result, loss reason or None, GPU ms)."""
        if maps is None:
            spent_ms, model = self._predict(self._candidate_model, T_key), self._candidate_model
        else:
            vertex_w, normal_w = self.icp.upload_model(*maps)
            spent_ms, model = 0.0, SimpleNamespace(vertex_w=vertex_w, normal_w=normal_w)
        icp, reason = self._reacquire(T_key, model)
        return icp, reason, spent_ms + icp.stage_ms

    @property
    def verify_reach(self) -> tuple[float, float]:
        """(metres, degrees) a verification may move the camera from a keyframe's pose: health's step limits."""
        h = self.config.health
        return h.max_translation_step_m, h.max_rotation_step_deg

    def correct(self, T_world_cam: np.ndarray) -> None:
        """The last good pose moved by a loop closure (the motion prior keeps its body-frame step)."""
        self.T_good = np.array(T_world_cam, np.float64)

    def reject(self) -> None:
        """The frame was lost."""
        self.since_good += 1

    def prior(self) -> np.ndarray:
        """The pose ICP starts from: the last good one moved by the last motion (constant velocity)
        when the previous frame was tracked and config.constant_velocity, else the last good one."""
        moving = self.config.constant_velocity and self.since_good == 1
        return self.T_good @ self.velocity if moving else self.T_good

    # -- ICP variants -----------------------------------------------------------------------------

    def _track(self, wide: bool, T_init: Optional[np.ndarray] = None, model=None,
               T_model: Optional[np.ndarray] = None) -> IcpResult:
        """ICP of the live maps against the tracking reference (the prediction from the last good
        pose, or the previous frame's maps), or against `model` (RaycastTargets raycast from T_model)."""
        icp, c = self.icp, self.config
        scale = c.reacquire_threshold_scale if wide else 1.0
        icp.distance_threshold_m = c.icp_distance_threshold_m * scale
        icp.angle_threshold_deg = min(89.0, c.icp_angle_threshold_deg * scale)
        live_v, live_n = self._live_maps()
        T_init = self.prior() if T_init is None else T_init
        if model is not None:
            return icp.track(live_v, live_n, model.vertex_w, model.normal_w, T_init, T_model)
        if c.tracking == "model":
            return icp.track(live_v, live_n, self._model.vertex_w, self._model.normal_w, T_init, self.T_good)
        prev_v, prev_n = self._previous
        return icp.track_frame_to_frame(live_v, live_n, prev_v, prev_n, self.T_good, T_init)

    def _reacquire(self, T_from: np.ndarray, model=None, frames_since: int = 1) -> tuple[IcpResult, Optional[str]]:
        """Wide-threshold ICP from T_from, refined with the normal thresholds; with the health
        verdict (None = passed) against T_from, which also asks for min_reacquire_inlier_share of the
        last tracked frame's inlier ratio. model: as `_track` (None: the tracking reference)."""
        health = self.config.health
        wide = self._track(wide=True, T_init=T_from, model=model, T_model=T_from)
        reason = assess(wide, T_from, health, frames_since)
        if reason is not None:
            return wide, reason
        fine = self._track(wide=False, T_init=wide.T_world_cam, model=model, T_model=T_from)
        fine = dataclasses.replace(fine, stage_ms=fine.stage_ms + wide.stage_ms,
                                   iterations=fine.iterations + wide.iterations, steps=wide.steps + fine.steps)
        reason = assess(fine, T_from, health, frames_since)
        floor = health.min_reacquire_inlier_share * self._last_inlier_ratio
        if reason is None and fine.inlier_ratio < floor:
            reason = (f"re-acquisition inlier ratio {fine.inlier_ratio:.2f} < {health.min_reacquire_inlier_share} x "
                      f"the last tracked frame's {self._last_inlier_ratio:.2f}")
        return fine, reason

    def _relocalise(self, depth_m: np.ndarray) -> tuple[list[IcpResult], float]:
        """(the passing ICP results from the candidate keyframes' poses, GPU ms spent): each
        candidate's model is raycast from its pose, then re-acquired against as from a good pose."""
        found, spent_ms = [], 0.0
        if self.keyframes is None:
            return found, spent_ms
        for T_key, _ in self.keyframes.candidates(depth_m):
            spent_ms += self._predict(self._candidate_model, T_key)
            icp, reason = self._reacquire(T_key, self._candidate_model)
            spent_ms += icp.stage_ms
            if reason is None:
                found.append(icp)
        return found, spent_ms
