"""Pose estimation's decisions (KinectFusion §3.5 and what a hand-held camera needs beyond it).

`Tracker.estimate` is the paper's "track" step for one frame: ICP of the live maps against the
tracking reference, started from the motion prior or from the sparse features' fit
(vkfusion.tracking.features), its result taken only when it agrees with that fit or, without
one, when its step and inliers fit the recent motion (vkfusion.tracking.motion) or a second
start confirms it; after lost frames, re-acquisition with widened thresholds and relocalisation
from the keyframes. Each result is judged by `health.assess`. Directions the geometry leaves
unconstrained stay at the motion prior (vkfusion.tracking.degeneracy, inside ICP) and the frame
is reported "degenerate".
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
from .features import FeatureMatcher, FeaturePose, FrameFeatures
from .health import assess
from .motion import Doubt, RecentMotion, constrained_distance, pose_distance
from .relocalisation import KeyframeDatabase


@dataclass
class Estimate:
    """One frame's tracking outcome: the ICP result, why the frame is lost (None = tracked), its
    state ("tracked", "degenerate", "reacquired", "relocalised" or "lost"), the feature fit it was
    checked against (None: no colour, or too few feature inliers), ICP's distance from that fit
    (metres, degrees; NaN without one), how many ICP starts were tried, and why the first start's
    healthy result was doubted (None: it was not; a result that failed health is the reason or
    the next start's business)."""

    icp: IcpResult
    reason: Optional[str]
    state: str
    features: Optional[FeaturePose] = None
    feature_disagreement: tuple[float, float] = (float("nan"), float("nan"))
    starts: int = 1
    doubt: Optional[str] = None


class Tracker:
    """The motion prior and the decisions of pose estimation for `KinectFusion`.

    icp: the ICP; live_maps(): (vertex Buffers, normal Buffers) of the live frame's pyramid;
    model: RaycastTargets of the prediction from the last good pose (frame-to-model); previous:
    (vertex, normal) Buffers of the previous frame's maps (frame-to-frame); predict(targets, T):
    raycasts the map from T into targets and returns GPU ms (for relocalisation candidates);
    candidate_model: RaycastTargets for those raycasts (None without relocalisation);
    features: a FeatureMatcher for frames with registered colour (None: depth only).

    Steps are measured per source frame (frame indices count the frames a stride skipped), so the
    health step limits and the plausibility test follow a camera read with --stride as they follow
    one at its own rate.
    """

    def __init__(self, config: FusionConfig, icp: ICP, live_maps: Callable, model, previous,
                 predict: Callable, keyframes: Optional[KeyframeDatabase], candidate_model,
                 features: Optional[FeatureMatcher] = None) -> None:
        self.config = config
        self.icp = icp
        self._live_maps = live_maps
        self._model = model
        self._previous = previous
        self._predict = predict
        self.keyframes = keyframes
        self._candidate_model = candidate_model
        self.features = features
        self.reset()

    def reset(self) -> None:
        """Forget the pose, the motion and the keyframes."""
        if self.keyframes is not None:
            self.keyframes.reset()
        self.T_good: Optional[np.ndarray] = None  # the last tracked pose
        self.velocity = np.eye(4)  # last tracked frame-to-frame motion (T_prev^-1 T), for the ICP start
        self.since_good = 0  # frames since the last tracked one (1: the previous frame was tracked)
        self._good_index: Optional[int] = None  # source frame index of the last tracked frame
        self._good_features: Optional[FrameFeatures] = None  # its features (seen from T_good)
        self.motion = RecentMotion(self.config.health)
        self.last_icp: Optional[IcpResult] = None  # of the last estimate

    @property
    def has_pose(self) -> bool:
        return self.T_good is not None

    def restore(self, T_world_cam: Optional[np.ndarray], velocity: np.ndarray) -> None:
        """Go on from a saved pose and motion (KinectFusion.load_map)."""
        self.T_good, self.velocity = T_world_cam, velocity
        self.since_good = 1
        self._good_index, self._good_features = None, None
        self.motion.clear()

    # -- the track step ---------------------------------------------------------------------------

    def estimate(self, frame_index: int, depth_m: np.ndarray, stage_ms: dict[str, float],
                 features: Optional[FrameFeatures] = None) -> Estimate:
        """Track the live frame (its maps are on the GPU; frame_index: its source frame index;
        depth_m: its (H, W) metres image, read only for relocalisation; features: its keypoints,
        None without registered colour; they are fitted to the last tracked frame's). A tracked
        previous frame: `_tracked`. After lost frames, re-acquisition from the last good pose (and
        from it moved on, and from the features' pose) and relocalisation from the keyframes
        compete: the passing result with the most inliers wins, as a wide search from the last
        good pose may settle on a wrong wall of a room the camera was carried across."""
        elapsed = 1 if self._good_index is None else max(1, frame_index - self._good_index)
        fit = self._feature_fit(features)
        est = self._tracked(fit, elapsed) if self.since_good == 1 else self._recovered(fit, depth_m, elapsed, stage_ms)
        self.last_icp = est.icp
        return est

    def _feature_fit(self, features: Optional[FrameFeatures]) -> Optional[FeaturePose]:
        if self.features is None or features is None or self._good_features is None:
            return None
        return self.features.pose(features, self._good_features, self.T_good)

    def _starts(self, fit: Optional[FeaturePose]) -> list[tuple[np.ndarray, bool]]:
        """ICP's starts in the order tried, (pose, wide): the prior, then the features' pose, or the
        features' first when they disagree with the prior; without features the prior, then a
        re-acquisition from the last good pose."""
        prior = self.prior()
        if fit is None:
            return [(prior, False), (self.T_good, True)]
        c = self.config.features
        m, deg = pose_distance(prior, fit.T_world_cam)
        if m <= c.prior_agreement_m and deg <= c.prior_agreement_deg:
            return [(prior, False), (fit.T_world_cam, False)]
        return [(fit.T_world_cam, False), (prior, False)]

    def _tracked(self, fit: Optional[FeaturePose], elapsed: int) -> Estimate:
        """The previous frame was tracked: ICP from each start in turn (`_starts`) until a result
        passes health and is not doubted (`_doubt`); without features, a doubted first result may
        stand after the second start (`_confirmed`). Otherwise the frame is lost with the first
        start's reason."""
        tried = []
        for T_start, wide in self._starts(fit):
            if wide:
                icp, reason = self._reacquire(T_start, frames_since=elapsed)
            else:
                icp = self._track(wide=False, T_init=T_start)
                reason = assess(icp, self.T_good, self.config.health, elapsed)
            doubt = None if reason is not None else self._doubt(icp, fit, elapsed)
            tried.append((icp, reason, doubt))
            if reason is None and doubt is None:
                return self._estimate(icp, None, "tracked", fit, tried)
        icp, reason, doubt = tried[0]
        if fit is None and reason is None and self._confirmed(icp, doubt, tried[1]):
            return self._estimate(icp, None, "tracked", fit, tried)
        return self._estimate(icp, reason or doubt.text, "lost", fit, tried)

    def _confirmed(self, icp: IcpResult, doubt: Doubt, second: tuple) -> bool:
        """Without features, whether a doubted healthy result stands after the second start: a
        step beyond the recent motion needs the second start to end where it did; a fallen inlier
        ratio only needs the second start not to end, healthy, elsewhere (`constrained_distance`:
        along the directions the geometry constrained)."""
        other, other_reason, _ = second
        if other_reason is not None:
            return doubt.kind == "inliers"
        m, deg = constrained_distance(icp, other.T_world_cam)
        h = self.config.health
        return m <= h.starts_agreement_m and deg <= h.starts_agreement_deg

    def _recovered(self, fit: Optional[FeaturePose], depth_m: np.ndarray, elapsed: int,
                   stage_ms: dict[str, float]) -> Estimate:
        """After lost frames: re-acquisition from the last good pose, from it moved on by the last
        motion over the frames since, and from the features' pose; and relocalisation. With a
        feature fit only results that agree with it count."""
        starts = [self.T_good]
        moved_on = self.T_good @ np.linalg.matrix_power(self.velocity, self.since_good)
        m, deg = pose_distance(self.T_good, moved_on)
        if m > 1e-3 or deg > 0.05:
            starts.append(moved_on)
        if fit is not None:
            starts.append(fit.T_world_cam)
        tried = [(*self._reacquire(T, frames_since=elapsed), None) for T in starts]
        found, spent_ms = self._relocalise(depth_m)
        if self.keyframes is not None:
            stage_ms["relocalise"] = spent_ms
        passing = [(r, "reacquired") for r, why, _ in tried if why is None]
        passing += [(r, "relocalised") for r in found]
        if fit is not None:
            passing = [(r, s) for r, s in passing if self._feature_doubt(r, fit) is None]
        if passing:
            best, state = max(passing, key=lambda p: p[0].inliers)
            return self._estimate(best, None, state, fit, tried)
        icp, reason, _ = tried[0]
        if reason is None:
            reason = self._feature_doubt(icp, fit).text
        return self._estimate(icp, reason, "lost", fit, tried)

    def _estimate(self, icp: IcpResult, reason: Optional[str], state: str, fit: Optional[FeaturePose],
                  tried: list) -> Estimate:
        if reason is None and state == "tracked" and icp.degenerate:
            state = "degenerate"
        gap = pose_distance(icp.T_world_cam, fit.T_world_cam) if fit is not None else (float("nan"),) * 2
        first_doubt = tried[0][2]
        return Estimate(icp, reason, state, fit, gap, len(tried), None if first_doubt is None else first_doubt.text)

    def _feature_doubt(self, icp: IcpResult, fit: FeaturePose) -> Optional[Doubt]:
        """Why ICP's result disagrees with the feature fit (None: it agrees): farther than the
        agreement bounds, widened for a fit of fewer than agreement_inliers inliers."""
        c = self.config.features
        m, deg = pose_distance(icp.T_world_cam, fit.T_world_cam)
        widen = max(1.0, np.sqrt(c.agreement_inliers / max(fit.inliers, 1)))
        if m > c.icp_agreement_m * widen or deg > c.icp_agreement_deg * widen:
            return Doubt("features", f"ICP and features ({fit.inliers} inliers) disagree by {100 * m:.1f} cm, {deg:.1f} deg")
        return None

    def _doubt(self, icp: IcpResult, fit: Optional[FeaturePose], elapsed: int) -> Optional[Doubt]:
        """Why a healthy ICP result is not taken as it is: it disagrees with the feature fit, or,
        without one, its inlier ratio fell or its step is beyond the recent motion
        (RecentMotion.doubt). None: taken."""
        if fit is not None:
            return self._feature_doubt(icp, fit)
        return self.motion.doubt(self.T_good, icp.T_world_cam, icp.inlier_ratio, elapsed)

    def accept(self, T_world_cam: np.ndarray, state: str, inlier_ratio: float, frame_index: Optional[int] = None,
               timestamp_s: float = 0.0, features: Optional[FrameFeatures] = None) -> None:
        """The frame was tracked (or given) at T_world_cam: it becomes the last good pose (with its
        features, the next frame's reference); the motion from the previous frame, when that one
        was tracked too, becomes the prior's velocity and, per source frame, the recent motion."""
        consecutive = self.T_good is not None and self.since_good == 1
        self.velocity = np.linalg.inv(self.T_good) @ T_world_cam if consecutive else np.eye(4)
        step_m = step_deg = None
        if consecutive and state in ("tracked", "degenerate", "known"):
            elapsed = 1 if self._good_index is None or frame_index is None else max(1, frame_index - self._good_index)
            step_m, step_deg = (x / elapsed for x in pose_distance(self.T_good, T_world_cam))
        self.motion.add(timestamp_s, step_m, step_deg, inlier_ratio if state in ("tracked", "degenerate") else None)
        self.T_good = T_world_cam
        self.since_good = 1
        self._good_index, self._good_features = frame_index, features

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
        recent tracked frames' median inlier ratio. model: as `_track` (None: the tracking reference)."""
        health = self.config.health
        wide = self._track(wide=True, T_init=T_from, model=model, T_model=T_from)
        reason = assess(wide, T_from, health, frames_since)
        if reason is not None:
            return wide, reason
        fine = self._track(wide=False, T_init=wide.T_world_cam, model=model, T_model=T_from)
        fine = dataclasses.replace(fine, stage_ms=fine.stage_ms + wide.stage_ms,
                                   iterations=fine.iterations + wide.iterations, steps=wide.steps + fine.steps)
        reason = assess(fine, T_from, health, frames_since)
        floor = health.min_reacquire_inlier_share * self.motion.inlier_ratio
        if reason is None and fine.inlier_ratio < floor:
            reason = (f"re-acquisition inlier ratio {fine.inlier_ratio:.2f} < {health.min_reacquire_inlier_share} x "
                      f"the recent tracked frames' {self.motion.inlier_ratio:.2f}")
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
