"""KinectFusion: measure -> track -> integrate -> predict, the paper's four stages, on the GPU."""
from __future__ import annotations

import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import trimesh

from . import _native
from .camera import Intrinsics
from .config import FusionConfig
from .engine import Buffer, CommandStream, default_context
from .errors import DataError
from .frame import Frame
from .icp import ICP
from .io.map_file import read_map_file
from .surface_measurement import SurfaceMeasurement
from .maps import make_map
from .tracking.loop_closure import ClosedLoop, LoopClosure
from .tracking.features import FeatureMatcher
from .tracking.pose_graph import information_of
from .tracking.relocalisation import KeyframeDatabase
from .tracking.tracker import Tracker
from .se3 import check_rigid
from .voxel_grid import pack_colors


@dataclass
class TrackingResult:
    """Outcome of `KinectFusion.process` for one frame.

    T_world_cam: (4, 4) float64 camera-to-world pose (world = first camera); the last good pose
        when the frame was lost. tracked: the pose was estimated (not lost). integrated: the frame
        was fused into the volume (a re-acquired or relocalised frame only moves the model
        prediction to its pose; the next frame, tracked against that prediction, is integrated).
    state: "initialised" (first frame), "tracked", "degenerate" (tracked, but the geometry
        constrained the directions in weak_directions weakly or not at all; along the free ones the
        pose follows the motion prior; integrated), "reacquired" (tracked again from the last good pose after lost frames),
        "relocalised" (found again from a keyframe's pose), "lost", or "known" (the pose was given:
        `process(frame, T_world_cam)`).
    reason: why the frame was lost (None otherwise). inliers, inlier_ratio, rms_residual_m,
    condition_number, update_norm, icp_iterations: ICP health of the last iteration (0/NaN on the
    first frame); icp_steps: every ICP reduction (vkfusion.icp.IcpStep). stage_ms: GPU
    milliseconds per stage ("features": host milliseconds of the feature detection, on a worker
    thread beside surface measurement, and of the fit). weak_directions: (k, 6) unit directions
    (wx, wy, wz in rad times the lever arm IcpResult.length_scale_m, tx, ty, tz in m; world frame,
    about the model camera centre)
    whose information in ICP's last iteration was below icp_weak_ratio of the strongest's, weakest
    first (those below icp_degeneracy_ratio were held at the motion prior); (0, 6) unless state is
    "degenerate". photometric_pixels: pixels of the photometric term in ICP's last iteration (0
    without it: config.icp_photometric off, no colour, or no reference from a tracked previous frame).
    feature_matches, feature_inliers: of the feature fit against the last tracked frame
    (vkfusion.tracking.features; 0 without registered colour or when the fit failed);
    feature_disagreement_m / _deg: how far the pose is from that fit (NaN without one);
    icp_starts: ICP starts tried (1 when the first was taken; 0 without tracking); doubt: why the
    first start's healthy result was doubted (it disagreed with the features, stepped beyond the
    recent motion, or its inlier ratio fell: vkfusion.tracking.tracker), None when it was not.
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
    weak_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    photometric_pixels: int = 0
    feature_matches: int = 0
    feature_inliers: int = 0
    feature_disagreement_m: float = float("nan")
    feature_disagreement_deg: float = float("nan")
    icp_starts: int = 0
    doubt: Optional[str] = None


INTEGRATED_STATES = ("initialised", "tracked", "degenerate", "known")  # the others only move the prediction


class KinectFusion:
    """Dense RGB-D fusion with frame-to-model ICP tracking (Newcombe et al., ISMAR 2011).

    intrinsics: depth camera; config: FusionConfig; device: Vulkan device index, name substring,
    Context or None. The first frame defines the world frame (T_world_cam = identity). The map
    (`volume`: a SparseTSDFVolume, or with config.map "dense" a TSDFVolume placed in front of the
    first camera as `config` says) is built from `config`. Lost frames are reported, not
    integrated, and re-acquired against the model from the last good pose with widened ICP
    thresholds, else relocalised from the poses of the keyframes (`keyframes`, a
    vkfusion.tracking.relocalisation.KeyframeDatabase kept while tracking holds) whose codes are nearest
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
                        min_translation_m=c.icp_min_translation_m, degeneracy_ratio=c.icp_degeneracy_ratio,
                        weak_ratio=c.icp_weak_ratio,
                        downsample_max_spread_m=c.icp_downsample_max_spread_m, device=self.context,
                        noise_weights=c.icp_noise_weights, model_level=self._pred_level,
                        photometric=c.icp_photometric, photometric_weight_m=c.icp_photometric_weight_m,
                        max_intensity_difference=c.icp_max_intensity_difference,
                        intensity_huber=c.icp_intensity_huber, band_levels=c.icp_intensity_band_levels,
                        reference_max_m=c.icp_photometric_reference_max_m,
                        reference_max_deg=c.icp_photometric_reference_max_deg)
        w, h = intrinsics.width, intrinsics.height
        self._stream = CommandStream(self.context)
        uses_color = c.color or c.icp_photometric
        self._color = Buffer(self.context, w * h * 4, "upload", "frame colour") if uses_color else None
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
        keyframes = KeyframeDatabase(intrinsics, r, c.depth_min_m, c.depth_max_m) if r.enabled else None
        candidate_model = _native.RaycastTargets(self.context, pred.width, pred.height) if r.enabled else None
        self._features = FeatureMatcher(intrinsics, c.features, (c.depth_min_m, c.depth_max_m)) \
            if c.features.enabled else None
        self._feature_worker = ThreadPoolExecutor(1, "vkfusion-features") if self._features is not None else None
        self.tracker = Tracker(c, self._icp, self._live_maps, self._model, (self._prev_v, self._prev_n),
                               self._predict, keyframes, candidate_model, self._features)
        self.loop_closure = LoopClosure(c.loop_closure, intrinsics) if r.enabled and c.loop_closure.enabled else None
        # called with (frames re-fused, frames to re-fuse) after each frame re-fused after a loop closure
        self.on_refuse: Optional[Callable[[int, int], None]] = None
        self.reset()

    @property
    def device_name(self) -> str:
        return self.context.selected["name"]

    @property
    def keyframes(self) -> Optional[KeyframeDatabase]:
        """The relocalisation keyframes (None when config.relocalisation is off)."""
        return self.tracker.keyframes

    def reset(self) -> None:
        """Forget the trajectory and empty the volume; the next frame starts a new world."""
        self.volume.reset()
        self.tracker.reset()
        if self.loop_closure is not None:
            self.loop_closure.reset()
        self.trajectory: list[tuple[float, np.ndarray]] = []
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

    def _live_maps(self) -> tuple[list, list]:
        native, levels = self._measure.native, self.config.pyramid_levels
        return [native.vertex_map(l) for l in range(levels)], [native.normal_map(l) for l in range(levels)]

    def _measure_frame(self, has_color: bool) -> dict[str, float]:
        """Surface measurement, and the intensity of the photometric term (ICP.record_intensity:
        the previous frame's, when it was tracked, may become the reference at its pose)."""
        s, tracker = self._stream, self.tracker
        s.begin()
        self._measure.record(s, self._map_levels)
        T_previous = tracker.T_good if tracker.since_good == 1 else None
        self._icp.record_intensity(s, self._color if has_color else None, T_previous)
        s.submit()
        s.wait()
        return dict(s.stage_ms)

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

    def process(self, frame: Frame, T_world_cam: Optional[np.ndarray] = None) -> TrackingResult:
        """Fuse one frame: measure, track (except on the first frame), integrate, predict.
        T_world_cam: the frame's known (4, 4) camera-to-world pose, in any world frame: no tracking,
        the frame is integrated there (state "known"); ValueError when it is not rigid.

        frame.depth_m: (H, W) float32 metres matching the intrinsics, 0 = invalid (depth outside
        [depth_min_m, depth_max_m] is ignored), or frame.depth_raw ((H, W) uint16 with
        depth_scale, see Frame), which is uploaded as is and converted on the GPU (metres =
        raw * (1 / depth_scale) in float32, within one float32 rounding of frame.depth_m);
        frame.color: optional (H, W, 3) uint8 RGB (tracked on, with config.icp_photometric, only
        when frame.color_registered).
        """
        if T_world_cam is not None:
            T_world_cam = check_rigid("T_world_cam", T_world_cam, tol=1e-3)
        self._upload_depth(frame)
        has_color = self._upload_color(frame)
        detecting = self._detect_features(frame)  # on the host while the device measures
        stage_ms = self._measure_frame(has_color and frame.color_registered)  # 1. surface measurement
        features = None if detecting is None else detecting.result()
        if features is not None:
            stage_ms["features"] = features.ms
        fuse_color = has_color and self.config.color
        result = self._pose(frame, T_world_cam, stage_ms, features)         # 2. pose estimation
        if result.tracked:
            if result.state in ("tracked", "degenerate"):
                result.T_world_cam = self._close_loop(frame, result.T_world_cam, stage_ms)  # may re-fuse the map
            T = result.T_world_cam
            self.tracker.accept(T, result.state, result.inlier_ratio, frame.index, frame.timestamp_s, features)
            result.integrated = result.state in INTEGRATED_STATES
            stage_ms.update(self.volume.prepare_view(self.intrinsics, T, self.config.depth_max_m,
                                                     lambda: frame.depth_m))
            for k, v in self._integrate_and_predict(T, fuse_color, result.integrated).items():  # 3. and 4.
                stage_ms[k] = stage_ms.get(k, 0.0) + v
            self.color_frames += int(fuse_color and result.integrated)
            if result.integrated:
                self._keep(frame, T, fuse_color, tracked=result.state != "known")
        else:
            self.tracker.reject()
        result.stage_ms = stage_ms
        self.trajectory.append((frame.timestamp_s, result.T_world_cam))
        return result

    def _detect_features(self, frame: Frame) -> Optional[Future]:
        """The frame's keypoints (vkfusion.tracking.features), detected on a worker thread: None
        without registered colour or with config.features off. A known pose needs none but keeps
        them as the next frame's reference."""
        if self._features is None or frame.color is None or not frame.color_registered:
            return None
        return self._feature_worker.submit(self._features.detect, frame.color, frame)

    def _keep(self, frame: Frame, T: np.ndarray, has_color: bool, tracked: bool) -> None:
        """A fused frame: a keyframe when it was tracked (its ICP is the odometry edge's
        information; a known pose has none) and is novel (a pose graph node), and kept for re-fusion."""
        keyframes, loops = self.tracker.keyframes, self.loop_closure
        if tracked and keyframes is not None and keyframes.is_novel(T):
            if keyframes.offer(frame.depth_m, T) and loops is not None:  # the depth is read only here
                loops.keyframe_added(T, information_of(self.tracker.last_icp))
        if loops is not None:
            loops.frame_fused(len(self.trajectory), frame, (self.config.depth_min_m, self.config.depth_max_m),
                              has_color, T)

    def _close_loop(self, frame: Frame, T: np.ndarray, stage_ms: dict[str, float]) -> np.ndarray:
        """The frame's pose after loop closure looked at it (LoopClosure.look): T, or the corrected
        pose when a loop closed (the map is then re-fused)."""
        if self.loop_closure is None:
            return T
        return self.loop_closure.look(len(self.trajectory), frame, T, self.tracker, self._refuse, stage_ms)

    def _refuse(self) -> tuple[int, float]:
        """Empties the map and fuses every stored frame again at its corrected pose, correcting the
        trajectory and the last good pose with them; (frames, wall ms)."""
        loops, c = self.loop_closure, self.config
        start = time.perf_counter()
        corrected = loops.corrected_poses()
        self.volume.reset()
        for done, (f, (i, T)) in enumerate(zip(loops.store.frames, corrected), 1):
            self.volume.integrate(loops.store.depth_m(f), loops.store.intrinsics, T, f.color, c.weighting)
            self.trajectory[i] = (self.trajectory[i][0], T)
            if self.on_refuse is not None:
                self.on_refuse(done, len(corrected))
        if corrected and corrected[-1][0] == len(self.trajectory) - 1:
            self.tracker.correct(corrected[-1][1])
        self._icp.forget_reference()
        return len(corrected), 1000.0 * (time.perf_counter() - start)

    @property
    def loops_closed(self) -> list[ClosedLoop]:
        """The loops closed so far (empty without loop closure)."""
        return [] if self.loop_closure is None else list(self.loop_closure.loops)

    def _pose(self, frame: Frame, T_world_cam: Optional[np.ndarray], stage_ms: dict[str, float],
              features) -> TrackingResult:
        """The frame's pose: given, the first (identity), or estimated by the tracker."""
        if T_world_cam is not None:
            return TrackingResult(frame.index, frame.timestamp_s, np.array(T_world_cam, np.float64), True, "known")
        if not self.tracker.has_pose:
            return TrackingResult(frame.index, frame.timestamp_s, np.eye(4), True, "initialised")
        est = self.tracker.estimate(frame.index, frame.depth_m, stage_ms, features)
        icp, tracked, fit = est.icp, est.reason is None, est.features
        stage_ms["icp"] = icp.stage_ms
        if fit is not None:
            stage_ms["features"] = stage_ms.get("features", 0.0) + fit.ms
        T = icp.T_world_cam if tracked else self.tracker.T_good.copy()
        gap_m, gap_deg = est.feature_disagreement
        return TrackingResult(frame.index, frame.timestamp_s, T, tracked, est.state, est.reason,
                              inliers=icp.inliers, inlier_ratio=icp.inlier_ratio, rms_residual_m=icp.rms_residual_m,
                              condition_number=icp.condition_number, update_norm=icp.update_norm,
                              icp_iterations=icp.iterations, icp_steps=icp.steps,
                              weak_directions=icp.weak_directions if tracked else np.zeros((0, 6)),
                              photometric_pixels=icp.photometric_pixels,
                              feature_matches=0 if fit is None else fit.matches,
                              feature_inliers=0 if fit is None else fit.inliers,
                              feature_disagreement_m=gap_m, feature_disagreement_deg=gap_deg,
                              icp_starts=est.starts, doubt=est.doubt)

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
        tr = self.tracker
        T_last = np.eye(4) if tr.T_good is None else tr.T_good
        self.volume.save(path, fusion_T_world_cam=T_last, fusion_velocity=tr.velocity,
                         fusion_has_pose=tr.has_pose, fusion_color_frames=self.color_frames)

    def load_map(self, path) -> None:
        """Replace the map with one written by `save_map` (its voxel size, truncation and weight cap
        must match this config's) and go on tracking from its last pose: the next frame is tracked
        against the map raycast from there. Loop closure stops (`loop_closure` becomes None): a
        loop re-fuses the map from the frames kept for it, and the frames behind a loaded map were
        not kept, so re-fusing would lose them."""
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
        f = read_map_file(path, arrays=False)
        has_pose = bool(f["fusion_has_pose"]) if "fusion_has_pose" in f else False
        if has_pose and not {"fusion_T_world_cam", "fusion_velocity"} <= set(f):
            raise DataError(path, "fusion_has_pose: true, but there is no fusion_T_world_cam or fusion_velocity")
        T = np.asarray(f["fusion_T_world_cam"], np.float64) if has_pose else None
        velocity = np.asarray(f["fusion_velocity"], np.float64) if has_pose else np.eye(4)
        self.color_frames = max(0, int(f["fusion_color_frames"])) if "fusion_color_frames" in f else 0
        self.volume = vol
        self.loop_closure = None
        self.tracker.restore(T, velocity)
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
