"""Loop closure: revisits found among the keyframes, a pose graph, and the map re-fused.

The relocalisation keyframes (vkfusion.tracking.relocalisation) are the pose graph's nodes
(vkfusion.tracking.pose_graph), joined in order by odometry edges. Every min_frames_between_tries
tracked frames, the keyframes at least `min_keyframes_apart` older are candidates when their fern
codes are near the live depth's (a place that looks the same) and their poses are near the tracked
pose, widened by what tracking could have drifted since them (the same place, seen again); the
most similar few are verified by ICP of the live frame against the keyframe's own depth, kept
in the frame store (not the map, which by then holds the returning camera's drifted copy of the
place). A verified match that moves the camera by more than the minimum correction, and by no more
than tracking could have drifted, is a loop: the frame becomes a node, joined to the old keyframe
by an edge with ICP's information; the graph is optimised with GTSAM, and the map is corrected by
re-fusing every fused frame at its corrected pose from the depth (and colour) kept for it at
`store_level` of the pyramid (`FrameStore`; BundleFusion's choice over InfiniTAM's submaps, see
docs/architecture.md). A frame's corrected pose is its anchor keyframe's corrected pose times the
frame's pose relative to that keyframe when it was fused.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..camera import Intrinsics
from ..config import LoopClosureConfig
from ..frame import Frame, raw_depth_to_m
from ..reference.surface_measurement import bilateral_filter, normal_map, pyramid_down, vertex_map
from .health import rotation_angle_deg, rotation_angles_deg
from .pose_graph import PoseGraph, information_of

__all__ = ["ClosedLoop", "FrameStore", "LoopClosure", "STORED_DEPTH_UNITS"]

STORED_DEPTH_UNITS = 5000.0  # stored depth: uint16 in 1/5000 m (0.2 mm, up to 13.1 m)


@dataclass
class StoredFrame:
    trajectory_index: int  # position in KinectFusion.trajectory
    depth: np.ndarray  # (h, w) uint16, depth_scale per metre, 0 = invalid
    depth_scale: float
    depth_range_m: tuple[float, float]  # what was fused of it
    color: Optional[np.ndarray]  # (h, w, 3) uint8 or None
    anchor: int  # pose graph node (keyframe) the frame's pose is kept relative to
    T_anchor_cam: np.ndarray  # (4, 4) the frame's pose in the anchor's frame


def downsample(image: np.ndarray, level: int) -> np.ndarray:
    """Every 2^level-th pixel of every 2^level-th row, (H >> level, W >> level, ...): depth keeps
    real measurements, with no averages across edges."""
    step = 1 << level
    h, w = image.shape[0] >> level, image.shape[1] >> level
    return np.ascontiguousarray(image[:h * step:step, :w * step:step])


def subsampled(intrinsics: Intrinsics, level: int) -> Intrinsics:
    """Intrinsics of `downsample(image, level)`: pixel (u, v) is pixel (u, v) * 2^level of the image."""
    s = 1 << level
    i = intrinsics
    return Intrinsics(i.width >> level, i.height >> level, i.fx / s, i.fy / s, i.cx / s, i.cy / s)


class FrameStore:
    """The fused frames' depth and colour at a pyramid level, and how to pose each."""

    def __init__(self, intrinsics: Intrinsics, level: int) -> None:
        self.level = level
        self.intrinsics = subsampled(intrinsics, level)
        self.frames: list[StoredFrame] = []

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def nbytes(self) -> int:
        return sum(f.depth.nbytes + (0 if f.color is None else f.color.nbytes) for f in self.frames)

    def add(self, trajectory_index: int, frame: Frame, depth_range_m: tuple[float, float], color: bool,
            anchor: int, T_anchor_cam: np.ndarray) -> None:
        """Keeps `frame` (its 16-bit depth as it is when it has one, else its metres in
        STORED_DEPTH_UNITS; its colour when `color`) as fused in depth_range_m, posed in `anchor`'s frame."""
        lo, hi = depth_range_m
        if frame.depth_raw is not None:
            depth, scale = downsample(frame.depth_raw, self.level), float(frame.depth_scale)
            raw_lo, raw_hi = frame.raw_valid_range_m()
            lo, hi = max(lo, raw_lo), min(hi, raw_hi)
        else:
            d = downsample(frame.depth_m, self.level)
            depth = np.clip(np.rint(np.where(np.isfinite(d), d, 0.0) * STORED_DEPTH_UNITS), 0, 65535).astype(np.uint16)
            scale = STORED_DEPTH_UNITS
        c = downsample(frame.color, self.level) if color and frame.color is not None else None
        self.frames.append(StoredFrame(trajectory_index, depth, scale, (lo, hi), c, anchor,
                                       np.array(T_anchor_cam, np.float64)))

    @staticmethod
    def depth_m(f: StoredFrame) -> np.ndarray:
        """(h, w) float32 metres of a stored frame, 0 where invalid or outside what was fused."""
        return raw_depth_to_m(f.depth, f.depth_scale, depth_range_m=f.depth_range_m)


@dataclass
class ClosedLoop:
    """One loop closed: the frame and keyframes it joined, how far it moved the camera, and its cost."""

    frame_index: int
    keyframe: int
    matched_keyframe: int
    dissimilarity: float
    correction_m: float
    correction_deg: float
    refused_frames: int
    optimise_ms: float
    refuse_ms: float

    def as_dict(self) -> dict:
        """summary.json's record (with refuse_ms_per_frame)."""
        d = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()}
        d["refuse_ms_per_frame"] = round(self.refuse_ms / max(1, self.refused_frames), 3)
        return d


class LoopClosure:
    """The pose graph over the keyframes, the frame store, and when to look for a loop."""

    def __init__(self, config: LoopClosureConfig, intrinsics: Intrinsics) -> None:
        self.config = config
        self.intrinsics = intrinsics
        self.reset()

    def reset(self) -> None:
        self.graph = PoseGraph()
        self.store = FrameStore(self.intrinsics, self.config.store_level)
        self.loops: list[ClosedLoop] = []
        self._key_stored: list[int] = []  # per node: its keyframe's place in the store
        self._last_try = self._last_loop = -(1 << 30)
        self._since_keyframe = 0

    # -- bookkeeping of every fused frame and keyframe ---------------------------------------------

    def keyframe_added(self, T_world_cam: np.ndarray, information: Optional[np.ndarray]) -> int:
        """A keyframe became a node; information: that of its frame's ICP (None for the first). The
        odometry edge to the previous node gets it times odometry_information_scale, divided by the
        frames between them."""
        scale = self.config.odometry_information_scale / max(1, self._since_keyframe)
        info = None if information is None else information * scale
        self._since_keyframe = 0
        self._key_stored.append(len(self.store))  # the keyframe's frame is the next one fused
        return self.graph.add_keyframe(T_world_cam, info if len(self.graph) else None)

    def frame_fused(self, trajectory_index: int, frame: Frame, depth_range_m: tuple[float, float], color: bool,
                    T_world_cam: np.ndarray) -> None:
        """A frame was fused at T_world_cam: kept for re-fusion, anchored to the newest keyframe
        (frames before the first keyframe are not kept)."""
        self._since_keyframe += 1
        anchor = len(self.graph) - 1
        if anchor >= 0:
            self.store.add(trajectory_index, frame, depth_range_m, color, anchor,
                           np.linalg.inv(self.graph.poses[anchor]) @ T_world_cam)

    # -- looking for a loop -----------------------------------------------------------------------

    def may_try(self, frame_number: int, keyframes: int) -> bool:
        """Whether to look for a loop at this frame: the last try and the last loop were long enough
        ago (a loop re-fuses every frame), and there are keyframes old enough."""
        c = self.config
        return (frame_number - self._last_try >= c.min_frames_between_tries and keyframes > c.min_keyframes_apart
                and frame_number - self._last_loop >= c.min_frames_between_loops)

    def tried(self, frame_number: int) -> None:
        self._last_try = frame_number

    def is_correction(self, T_tracked: np.ndarray, T_matched: np.ndarray) -> tuple[bool, float, float]:
        """(whether the match moves the camera by more than a minimum correction, metres, degrees)."""
        step = np.linalg.inv(T_tracked) @ T_matched
        dt, dr = float(np.linalg.norm(step[:3, 3])), rotation_angle_deg(step[:3, :3])
        return dt > self.config.min_correction_m or dr > self.config.min_correction_deg, dt, dr

    def drift_allowance(self, T_tracked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((K,) metres, (K,) degrees) tracking could have drifted since each keyframe: max_drift_share
        of the path from it over the later keyframes to T_tracked (metres between their positions,
        degrees between their orientations), each plus the minimum correction."""
        poses = np.array([*self.graph.poses, T_tracked], np.float64)
        step_m = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
        R = np.einsum("kji,kjl->kil", poses[:-1, :3, :3], poses[1:, :3, :3])  # R_k^T R_k+1
        step_deg = rotation_angles_deg(R)
        c = self.config
        walked_m, turned_deg = np.cumsum(step_m[::-1])[::-1], np.cumsum(step_deg[::-1])[::-1]
        return (c.max_drift_share * walked_m + c.min_correction_m,
                c.max_drift_share * turned_deg + c.min_correction_deg)

    def is_plausible(self, matched: int, T_tracked: np.ndarray, correction_m: float, correction_deg: float) -> bool:
        """Whether a correction is one tracking could have drifted by since keyframe `matched`
        (`drift_allowance`)."""
        metres, degrees = self.drift_allowance(T_tracked)
        return correction_m <= metres[matched] and correction_deg <= degrees[matched]

    def candidates(self, depth_m: np.ndarray, T: np.ndarray, keyframes, reach_m: float,
                   reach_deg: float) -> list[tuple[int, float]]:
        """(keyframe, dissimilarity) of up to verify_candidates keyframes at least min_keyframes_apart
        old, most similar first, whose fern codes are within max_dissimilarity of the live depth's
        and whose poses are within what verification can move the camera (reach_m, reach_deg) plus
        what tracking could have drifted since them (`drift_allowance`) of the tracked pose T: a
        keyframe farther away could only give an implausible correction, however alike it looks
        (the house's rooms look alike)."""
        c = self.config
        d = keyframes.dissimilarities(depth_m, len(keyframes) - c.min_keyframes_apart)
        if d is None:
            return []
        metres, degrees = self.drift_allowance(T)
        poses = keyframes.poses[:len(d)]
        apart_m = np.linalg.norm(poses[:, :3, 3] - T[:3, 3], axis=1)
        R = np.einsum("kji,jl->kil", poses[:, :3, :3], T[:3, :3])
        apart_deg = rotation_angles_deg(R)
        near = (apart_m <= reach_m + metres[:len(d)]) & (apart_deg <= reach_deg + degrees[:len(d)])
        chosen = np.flatnonzero(near & (d <= c.max_dissimilarity))
        chosen = chosen[np.argsort(d[chosen], kind="stable")][:c.verify_candidates]
        return [(int(k), float(d[k])) for k in chosen]

    def keyframe_maps(self, k: int, T_key: np.ndarray, intrinsics: Intrinsics, level: int, config):
        """((h, w, 3) float32 world-frame vertices, normals; NaN invalid) of keyframe k's stored depth
        at pyramid `level` (intrinsics: the full image's) seen from T_key, measured as the live frame
        is (config: the FusionConfig's bilateral filter, scaled to the store's level, and
        pyramid), for ICP's model; None when the store is coarser than `level` or the keyframe's
        frame was not kept."""
        if level < self.store.level or k >= len(self._key_stored) or self._key_stored[k] >= len(self.store):
            return None
        depth = FrameStore.depth_m(self.store.frames[self._key_stored[k]])
        scale = 2.0 ** self.store.level
        depth = bilateral_filter(depth, config.bilateral_sigma_space_px / scale, config.bilateral_sigma_depth_m,
                                 int(np.ceil(config.bilateral_radius_px / scale)))
        for _ in range(level - self.store.level):
            depth = pyramid_down(depth, 3.0 * config.bilateral_sigma_depth_m)
        vertex = vertex_map(depth, subsampled(intrinsics, level))
        normal = normal_map(vertex)
        valid = (vertex[..., 3] == 1.0) & (normal[..., 3] == 1.0)
        R, t = T_key[:3, :3], T_key[:3, 3]
        vertex_w = np.where(valid[..., None], vertex[..., :3] @ R.T + t, np.nan).astype(np.float32)
        normal_w = np.where(valid[..., None], normal[..., :3] @ R.T, np.nan).astype(np.float32)
        return vertex_w, normal_w

    def look(self, frame_number: int, frame: Frame, T: np.ndarray, tracker, refuse: Callable,
             stage_ms: dict[str, float]) -> np.ndarray:
        """The frame's pose after looking for a loop at it (frame_number: its place in the run; T:
        its tracked pose; tracker: the vkfusion.tracking.tracker.Tracker, for its keyframes and its
        verification; refuse(): re-fuses the map at `corrected_poses`, returning (frames, ms)). The
        `candidates` are verified against their stored depth, most similar first; the first match
        that moves the frame, by no more than tracking could have drifted (`is_plausible`), makes
        the frame a node with a loop edge; the pose graph is optimised, the keyframes move, the map
        is re-fused. Returns T, or the corrected pose."""
        keyframes, c = tracker.keyframes, self.config
        if not self.may_try(frame_number, len(keyframes)):
            return T
        self.tried(frame_number)
        reach_m, reach_deg = tracker.verify_reach
        matches = self.candidates(frame.depth_m, T, keyframes, reach_m, reach_deg)
        if not matches:
            return T
        found = self._verify(matches, T, tracker, stage_ms)
        if found is None or not keyframes.offer(frame.depth_m, T, novel_only=False):
            return T
        k, d, icp, dt, dr = found
        T_key = keyframes.pose(k)
        j = self.keyframe_added(T, information_of(tracker.last_icp))
        start = time.perf_counter()
        nodes = self.close(k, j, np.linalg.inv(T_key) @ icp.T_world_cam, information_of(icp))
        optimise_ms = 1000.0 * (time.perf_counter() - start)
        keyframes.set_poses(np.stack(nodes))
        refused, refuse_ms = refuse()
        stage_ms["loop_optimise"], stage_ms["refuse"] = optimise_ms, refuse_ms
        self.loops.append(ClosedLoop(frame.index, j, k, d, dt, dr, refused, optimise_ms, refuse_ms))
        return nodes[j]

    def _verify(self, matches: list[tuple[int, float]], T: np.ndarray, tracker, stage_ms: dict[str, float]):
        """The first of the matched keyframes (most similar first) that the live frame verifies
        against and that moves it plausibly: (keyframe, dissimilarity, ICP result, metres, degrees),
        or None. The verifications' GPU ms add up in stage_ms["loop_verify"]."""
        stage_ms["loop_verify"] = 0.0
        for k, d in matches:
            T_key = tracker.keyframes.pose(k)
            maps = self.keyframe_maps(k, T_key, tracker.icp.intrinsics, tracker.icp.model_level, tracker.config)
            icp, reason, spent_ms = tracker.verify(T_key, maps)
            stage_ms["loop_verify"] += spent_ms
            closes, dt, dr = self.is_correction(T, icp.T_world_cam)
            if reason is None and closes and self.is_plausible(k, T, dt, dr):
                return k, d, icp, dt, dr
        return None

    def close(self, matched: int, new_node: int, T_matched_new: np.ndarray, information: np.ndarray) -> list[np.ndarray]:
        """Adds the loop edge (node `new_node` seen from node `matched` at T_matched_new) and
        optimises; returns every node's corrected pose."""
        self.graph.add_loop(matched, new_node, T_matched_new, information)
        self._last_loop = self._last_try
        return self.graph.optimise()

    def corrected_poses(self) -> list[tuple[int, np.ndarray]]:
        """(trajectory index, corrected T_world_cam) of every stored frame, from the graph's poses."""
        nodes = self.graph.poses
        return [(f.trajectory_index, nodes[f.anchor] @ f.T_anchor_cam) for f in self.store.frames]
