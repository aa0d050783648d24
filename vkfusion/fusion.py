"""KinectFusion: measure -> track -> integrate -> predict, the paper's four stages, on the GPU."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import trimesh

from . import _native
from .camera import Intrinsics
from .config import FusionConfig
from .engine import Buffer, CommandStream, default_context
from .frame import Frame
from .icp import ICP, IcpResult
from .surface_measurement import SurfaceMeasurement
from .tracking_health import assess
from .maps import make_map
from .relocalisation import KeyframeDatabase
from .se3 import check_rigid
from .voxel_grid import pack_colors


@dataclass
class TrackingResult:
    """Outcome of `KinectFusion.process` for one frame.

    T_world_cam: (4, 4) float64 camera-to-world pose (world = first camera); the last good pose
        when the frame was lost. tracked: the pose was estimated (not lost). integrated: the frame
        was fused into the volume (a re-acquired or relocalised frame only moves the model
        prediction to its pose; the next frame, tracked against that prediction, is integrated).
    state: "initialised" (first frame), "tracked", "reacquired" (tracked again from the last good
        pose after lost frames), "relocalised" (found again from a keyframe's pose), "lost", or
        "known" (the pose was given: `process(frame, T_world_cam)`).
    reason: why the frame was lost (None otherwise). inliers, inlier_ratio, rms_residual_m,
    condition_number, update_norm, icp_iterations: ICP health of the last iteration (0/NaN on the
    first frame); icp_steps: every ICP reduction (vkfusion.icp.IcpStep). stage_ms: GPU
    milliseconds per stage.
    """

    frame_index: int
    timestamp_s: float
    T_world_cam: np.ndarray
    tracked: bool
    state: str
    reason: Optional[str] = None
    integrated: bool = False
    inliers: int = 0
    inlier_ratio: float = float("nan")
    rms_residual_m: float = float("nan")
    condition_number: float = float("nan")
    update_norm: float = float("nan")
    icp_iterations: int = 0
    icp_steps: tuple = ()
    stage_ms: dict[str, float] = field(default_factory=dict)


class KinectFusion:
    """Dense RGB-D fusion with frame-to-model ICP tracking (Newcombe et al., ISMAR 2011).

    intrinsics: depth camera; config: FusionConfig; device: Vulkan device index, name substring,
    Context or None. The first frame defines the world frame (T_world_cam = identity). The map
    (`volume`: a SparseTSDFVolume, or with config.map "dense" a TSDFVolume placed in front of the
    first camera as `config` says) is built from `config`. Lost frames are reported, not
    integrated, and re-acquired against the model from the last good pose with widened ICP
    thresholds, else relocalised from the poses of the keyframes (`keyframes`, a
    vkfusion.relocalisation.KeyframeDatabase kept while tracking holds) whose codes are nearest
    the frame's.
    """

    def __init__(self, intrinsics: Intrinsics, config: FusionConfig = FusionConfig(), device=None) -> None:
        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics must be a vkfusion.Intrinsics, got {type(intrinsics).__name__}")
        if not isinstance(config, FusionConfig):
            raise ValueError(f"config must be a FusionConfig, got {type(config).__name__}")
        self.intrinsics = intrinsics
        self.config = config
        self.context = default_context(device)
        c = config
        self.volume = make_map(c, device=self.context)
        self._pred_level = c.effective_prediction_level(intrinsics.width)
        # Live vertex/normal maps are computed only where something reads them: the levels ICP
        # iterates at, and the prediction level that frame-to-frame tracking keeps.
        self._map_levels = {l for l, n in enumerate(c.icp_iterations) if n > 0}
        if c.tracking == "frame":
            self._map_levels.add(self._pred_level)
        # Integration reads the raw depth, so the bilateral filter runs at the finest level tracking
        # reads (the live maps and the prediction's depth hint): with ICP off at level 0, on a
        # quarter of the pixels.
        filter_level = min(self._map_levels | {self._pred_level})
        self._measure = SurfaceMeasurement(intrinsics, c.pyramid_levels, c.bilateral_sigma_space_px,
                                           c.bilateral_sigma_depth_m, c.bilateral_radius_px, filter_level,
                                           device=self.context)
        self._icp = ICP(intrinsics, c.pyramid_levels, c.icp_iterations, c.icp_distance_threshold_m,
                        c.icp_angle_threshold_deg, min_rotation_rad=c.icp_min_rotation_rad,
                        min_translation_m=c.icp_min_translation_m, max_condition_number=c.health.max_condition_number,
                        downsample_max_spread_m=c.icp_downsample_max_spread_m, device=self.context,
                        noise_weights=c.icp_noise_weights, model_level=self._pred_level)
        w, h = intrinsics.width, intrinsics.height
        self._stream = CommandStream(self.context)
        self._color = Buffer(self.context, w * h * 4, "upload", "frame colour") if c.color else None
        self._intr = intrinsics.as_array()
        # Tracking predicts the model at pyramid level _pred_level (its intrinsics and size).
        pred = intrinsics.scaled(self._pred_level)
        self._pred_intr = pred.as_array()
        self._model = _native.RaycastTargets(self.context, pred.width, pred.height)
        self._prev_v = Buffer(self.context, pred.width * pred.height * 16, "device", "previous live vertex map")
        self._prev_n = Buffer(self.context, pred.width * pred.height * 16, "device", "previous live normal map")
        # The prediction is raycast from the pose whose depth was just integrated, so the model
        # surface along each ray lies within the truncation band of that measurement (plus noise):
        # search only there (at level > 0 the measurement is that level of the filtered pyramid).
        self._hint_window_m = 1.5 * c.effective_truncation_m
        r = c.relocalisation
        self.keyframes = KeyframeDatabase(intrinsics, r, c.depth_min_m, c.depth_max_m) if r.enabled else None
        self._candidate_model = _native.RaycastTargets(self.context, pred.width, pred.height) if r.enabled else None
        self.reset()

    @property
    def device_name(self) -> str:
        return self.context.selected["name"]

    def reset(self) -> None:
        """Forget the trajectory and empty the volume; the next frame starts a new world."""
        self.volume.reset()
        if self.keyframes is not None:
            self.keyframes.reset()
        self.trajectory: list[tuple[float, np.ndarray]] = []
        self._T_good: Optional[np.ndarray] = None
        self._velocity = np.eye(4)  # last tracked frame-to-frame motion (T_prev^-1 T), for the ICP start
        self._since_good = 0
        self._last_inlier_ratio = 0.0  # of the last tracked frame, for re-acquisitions
        self.color_frames = 0  # integrated frames that carried colour

    # -- the four stages --------------------------------------------------------------------
    def _check_frame(self, frame: Frame) -> np.ndarray:
        depth = frame.depth_m
        if not isinstance(depth, np.ndarray) or depth.dtype != np.float32 or depth.ndim != 2:
            raise ValueError(f"frame.depth_m must be a 2-D float32 array in metres, got "
                             f"{getattr(depth, 'dtype', type(depth))} {getattr(depth, 'shape', '')}")
        self.intrinsics.check_image("frame.depth_m", depth)
        c = self.config
        depth = np.where(np.isfinite(depth) & (depth >= c.depth_min_m) & (depth <= c.depth_max_m), depth, 0.0)
        return depth.astype(np.float32)

    def _upload_color(self, frame: Frame) -> bool:
        if self._color is None or frame.color is None:
            return False
        color = frame.color
        if color.dtype != np.uint8 or color.shape != (self.intrinsics.height, self.intrinsics.width, 3):
            raise ValueError(f"frame.color must be ({self.intrinsics.height}, {self.intrinsics.width}, 3) uint8, "
                             f"got {color.dtype} {color.shape}")
        self._color.upload(pack_colors(color))
        return True

    def _upload_depth(self, frame: Frame) -> None:
        """The 16-bit image when the frame has one (converted on the GPU), else host metres."""
        c = self.config
        if frame.depth_raw is None:
            self._measure.upload_depth_m(self._check_frame(frame))
            return
        lo, hi = frame.raw_valid_range_m()
        lo, hi = max(lo, c.depth_min_m), min(hi, c.depth_max_m)
        if lo > hi:  # the loader's and the configuration's depth ranges do not overlap
            self._measure.upload_depth_m(np.zeros(frame.depth_raw.shape, np.float32))
            return
        self._measure.upload_depth_raw(frame.depth_raw, frame.depth_scale, lo, hi)

    def _measure_frame(self) -> dict[str, float]:
        s = self._stream
        s.begin()
        self._measure.record(s, self._map_levels)
        s.submit()
        s.wait()
        return dict(s.stage_ms)

    def _track(self, wide: bool, T_init: Optional[np.ndarray] = None, model=None,
               T_model: Optional[np.ndarray] = None) -> IcpResult:
        """ICP of the live maps against the tracking reference (the prediction from the last good
        pose, or the previous frame's maps), or against `model` (RaycastTargets raycast from T_model)."""
        icp, c = self._icp, self.config
        scale = c.reacquire_threshold_scale if wide else 1.0
        icp.distance_threshold_m = c.icp_distance_threshold_m * scale
        icp.angle_threshold_deg = min(89.0, c.icp_angle_threshold_deg * scale)
        native = self._measure.native
        live_v = [native.vertex_map(l) for l in range(c.pyramid_levels)]
        live_n = [native.normal_map(l) for l in range(c.pyramid_levels)]
        if T_init is None:
            moving = c.constant_velocity and self._since_good == 1
            T_init = self._T_good @ self._velocity if moving else self._T_good
        if model is not None:
            return icp.track(live_v, live_n, model.vertex_w, model.normal_w, T_init, T_model)
        if c.tracking == "model":
            return icp.track(live_v, live_n, self._model.vertex_w, self._model.normal_w, T_init, self._T_good)
        return icp.track_frame_to_frame(live_v, live_n, self._prev_v, self._prev_n, self._T_good, T_init)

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

    def _relocalise(self, frame: Frame) -> tuple[list[IcpResult], float]:
        """(the passing ICP results from the candidate keyframes' poses, GPU ms spent): each
        candidate's model is raycast from its pose, then re-acquired against as from a good pose."""
        found, spent_ms = [], 0.0
        if self.keyframes is None:
            return found, spent_ms
        for T_key, _ in self.keyframes.candidates(frame.depth_m):
            spent_ms += self._predict(self._candidate_model, T_key)
            icp, reason = self._reacquire(T_key, self._candidate_model)
            spent_ms += icp.stage_ms
            if reason is None:
                found.append(icp)
        return found, spent_ms

    def _predict(self, targets, T: np.ndarray) -> float:
        """Raycasts the model from T into targets (no depth hint); GPU ms."""
        s, c = self._stream, self.config
        self.volume.prepare_view(self.intrinsics, T, c.depth_max_m)
        s.begin()
        self.volume.record_raycast(s, targets, self._pred_intr, T.astype(np.float32).ravel(), c.depth_min_m, np.inf)
        s.submit()
        s.wait()
        return sum(s.stage_ms.values())

    def _integrate_and_predict(self, T: np.ndarray, has_color: bool, integrate: bool = True) -> dict[str, float]:
        """One submission: integrate the frame (when asked) and predict the model from T; a sparse map
        that grew to fit the frame is given the frame again (only its missing blocks are fused). A
        sparse map with blocks in host memory is given its new blocks' stored copies between the two
        (two submissions)."""
        stage_ms: dict[str, float] = {}

        def add(spent: dict[str, float]) -> None:
            for k, v in spent.items():
                stage_ms[k] = stage_ms.get(k, 0.0) + v

        split = integrate and self.volume.absorbs_after_integration
        while True:
            add(self._record_integrate_and_predict(T, has_color, integrate, predict=not split))
            if not integrate or self.volume.finish_integration():
                break
        if integrate:
            add(self.volume.absorb_new_blocks())
        if split:
            add(self._record_integrate_and_predict(T, has_color, integrate=False, predict=True))
        return stage_ms

    def _record_integrate_and_predict(self, T: np.ndarray, has_color: bool, integrate: bool,
                                      predict: bool = True) -> dict[str, float]:
        s, c = self._stream, self.config
        w, h = self.intrinsics.width, self.intrinsics.height
        T32 = T.astype(np.float32).ravel()
        weighting = getattr(_native.Weighting, c.weighting)
        s.begin()
        if integrate:
            self.volume.record_integrate(s, self._measure.native.raw_depth_m(), self._color if has_color else None,
                                         w, h, self._intr, T32, weighting)
        level, measured = self._pred_level, self._measure.native
        if predict and c.tracking == "model":
            hint = measured.raw_depth_m() if level == 0 else measured.depth(level)
            self.volume.record_raycast(s, self._model, self._pred_intr, T32, c.depth_min_m, np.inf, hint,
                                       self._hint_window_m)
        elif predict:
            s.begin_stage("copy_live_maps")
            s.copy(measured.vertex_map(level), self._prev_v, self._prev_v.size)
            s.copy(measured.normal_map(level), self._prev_n, self._prev_n.size)
            s.end_stage()
        s.submit()
        s.wait()
        return dict(s.stage_ms)

    def _track_or_find(self, frame: Frame, stage_ms: dict[str, float]) -> tuple[IcpResult, Optional[str], str]:
        """(ICP result, loss reason or None, state): tracking after a good frame; after lost ones,
        re-acquisition from the last good pose and relocalisation from the keyframes (its ms in
        stage_ms), of which the passing result with the most inliers wins: a wide search from the
        last good pose may settle on a wrong wall of a room the camera was carried across."""
        if self._since_good == 1:
            icp = self._track(wide=False)
            return icp, assess(icp, self._T_good, self.config.health), "tracked"
        icp, reason = self._reacquire(self._T_good, frames_since=self._since_good)
        found, spent_ms = self._relocalise(frame)
        if self.keyframes is not None:
            stage_ms["relocalise"] = spent_ms
        best = max(found, key=lambda r: r.inliers, default=None)
        if best is not None and (reason is not None or best.inliers > icp.inliers):
            return best, None, "relocalised"
        return (icp, None, "reacquired") if reason is None else (icp, reason, "lost")

    def process(self, frame: Frame, T_world_cam: Optional[np.ndarray] = None) -> TrackingResult:
        """Fuse one frame: measure, track (except on the first frame), integrate, predict.
        T_world_cam: the frame's known (4, 4) camera-to-world pose, in any world frame: no tracking,
        the frame is integrated there (state "known"); ValueError when it is not rigid.

        frame.depth_m: (H, W) float32 metres matching the intrinsics, 0 = invalid (depth outside
        [depth_min_m, depth_max_m] is ignored), or frame.depth_raw ((H, W) uint16 with
        depth_scale, see Frame), which is uploaded as is and converted on the GPU (metres =
        raw * (1 / depth_scale) in float32, within one float32 rounding of frame.depth_m);
        frame.color: optional (H, W, 3) uint8 RGB.
        """
        if T_world_cam is not None:
            T_world_cam = check_rigid("T_world_cam", T_world_cam, tol=1e-3)
        self._upload_depth(frame)
        has_color = self._upload_color(frame)
        stage_ms = self._measure_frame()
        if T_world_cam is not None:
            T = np.array(T_world_cam, dtype=np.float64)
            result = TrackingResult(frame.index, frame.timestamp_s, T, True, "known")
        elif self._T_good is None:
            T = np.eye(4)
            result = TrackingResult(frame.index, frame.timestamp_s, T, True, "initialised")
        else:
            icp, reason, state = self._track_or_find(frame, stage_ms)
            stage_ms["icp"] = icp.stage_ms
            tracked = reason is None
            T = icp.T_world_cam if tracked else self._T_good.copy()
            state = state if tracked else "lost"
            result = TrackingResult(frame.index, frame.timestamp_s, T, tracked, state, reason,
                                    inliers=icp.inliers, inlier_ratio=icp.inlier_ratio,
                                    rms_residual_m=icp.rms_residual_m, condition_number=icp.condition_number,
                                    update_norm=icp.update_norm, icp_iterations=icp.iterations,
                                    icp_steps=icp.steps)
        if result.tracked:
            consecutive = self._T_good is not None and self._since_good == 1
            self._velocity = np.linalg.inv(self._T_good) @ T if consecutive else np.eye(4)
            result.integrated = result.state in ("initialised", "tracked", "known")
            stage_ms.update(self.volume.prepare_view(self.intrinsics, T, self.config.depth_max_m,
                                                     lambda: frame.depth_m))
            for k, v in self._integrate_and_predict(T, has_color, result.integrated).items():
                stage_ms[k] = stage_ms.get(k, 0.0) + v
            self.color_frames += int(has_color and result.integrated)
            if result.integrated and self.keyframes is not None and self.keyframes.is_novel(T):
                self.keyframes.offer(frame.depth_m, T)  # the depth is read (and encoded) only here
            self._T_good = T
            self._since_good = 1
            if result.state not in ("initialised", "known"):
                self._last_inlier_ratio = result.inlier_ratio
        else:
            self._since_good += 1
        result.stage_ms = stage_ms
        self.trajectory.append((frame.timestamp_s, result.T_world_cam))
        return result

    def prediction_coverage(self) -> float:
        """Share of the last frame's valid depth pixels at the prediction level (the filtered pyramid)
        for which the model prediction (raycast from the pose just processed) found a surface; NaN
        when the frame had no valid pixel or frame-to-frame tracking keeps no prediction. Reads both
        back from the GPU: for reports, not for every frame of a run."""
        if self.config.tracking != "model":
            return float("nan")
        level = self._pred_level
        pred = self.intrinsics.scaled(level)
        w, h = pred.width, pred.height
        depth_buffer = self._measure.native.raw_depth_m() if level == 0 else self._measure.native.depth(level)
        live = depth_buffer.download(w * h * 4).view(np.float32) > 0
        model = self._model.vertex_w.download(w * h * 16).view(np.float32).reshape(-1, 4)[:, 3] > 0
        return float(np.sum(live & model) / np.sum(live)) if np.any(live) else float("nan")

    def export_mesh(self, path, min_weight: float = 0.0) -> tuple[int, int]:
        """Write the fused surface to `path` as a binary PLY (`extract_mesh`'s mesh; the sparse map
        streams it chunk by chunk, so it may be larger than host or device memory holds at once);
        returns (vertices, triangles). The file appears only when complete."""
        if hasattr(self.volume, "export_mesh"):
            return self.volume.export_mesh(path, min_weight, color=self.color_frames > 0)
        from .io.mesh import save_mesh

        mesh = self.extract_mesh(min_weight)
        save_mesh(mesh, path)
        return len(mesh.vertices), len(mesh.faces)

    def save_map(self, path) -> None:
        """Write the map and what tracking needs to go on from the last frame (its pose and motion)
        to one .npz file (SparseTSDFVolume.save's format plus fusion_* fields); `load_map` reads it."""
        if self.volume.kind != "sparse":
            raise ValueError("save_map needs the sparse map (config.map 'sparse')")
        T_last = np.eye(4) if self._T_good is None else self._T_good
        self.volume.save(path, fusion_T_world_cam=T_last, fusion_velocity=self._velocity,
                         fusion_has_pose=self._T_good is not None, fusion_color_frames=self.color_frames)

    def load_map(self, path) -> None:
        """Replace the map with one written by `save_map` (its voxel size, truncation and weight cap
        must match this config's) and go on tracking from its last pose: the next frame is tracked
        against the map raycast from there."""
        from .maps import SparseTSDFVolume

        if self.config.map != "sparse":
            raise ValueError("load_map needs the sparse map (config.map 'sparse')")
        vol = SparseTSDFVolume.load(path, device=self.context, device_budget_bytes=self.volume.device_budget_bytes)
        c = self.config
        for name, mine, theirs in (("voxel_size_m", c.voxel_size_m, vol.voxel_size_m),
                                   ("truncation_m", c.effective_truncation_m, vol.truncation_m),
                                   ("max_weight", c.max_weight, vol.max_weight)):
            if not np.isclose(mine, theirs, rtol=1e-6):
                raise ValueError(f"{path}: the saved map has {name} {theirs:g}, this configuration {mine:g}")
        with np.load(path) as f:
            has_pose = bool(f["fusion_has_pose"]) if "fusion_has_pose" in f.files else False
            T = np.asarray(f["fusion_T_world_cam"], np.float64) if has_pose else None
            velocity = np.asarray(f["fusion_velocity"], np.float64) if has_pose else np.eye(4)
            self.color_frames = int(f["fusion_color_frames"]) if "fusion_color_frames" in f.files else 0
        self.volume = vol
        self._T_good, self._velocity = T, velocity
        self._since_good = 1
        if T is not None and self.config.tracking == "model":
            self._predict(self._model, T)

    def extract_mesh(self, min_weight: float = 0.0):
        """The fused surface as a trimesh.Trimesh in world metres (marching cubes on the GPU), with
        vertex colours only when some integrated frame carried colour (`color_frames` > 0); cells
        with a corner of weight <= min_weight (in [0, max_weight)) are left out."""
        mesh = self.volume.extract_mesh(min_weight)
        if self.color_frames == 0:  # the colour grid was never written: every vertex would be black
            mesh.visual = trimesh.visual.ColorVisuals(mesh)
        return mesh
