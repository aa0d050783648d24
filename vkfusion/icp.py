"""Pose estimation (KinectFusion §3.5): coarse-to-fine point-to-plane ICP, frame-to-model.

One GPU reduction per iteration (vkf::Icp, shaders/icp_reduce*.comp) yields the normal equations
of the linearised point-to-plane error; the host solves them in float64 and updates the pose.

Conventions: the increment x = (wx, wy, wz, tx, ty, tz) (rad, m) is taken about the model camera
centre c (world): T_new = Tr(c) exp(x) Tr(-c) T_est, with r = n_model . (v_w - v_model),
J = [((v_w - c) x n_model), n_model] and (J^T J) x = -(J^T r). Rotating about c rather than the
world origin keeps the float32 sums well scaled wherever the world origin is.

With the photometric term (photometric=True and a reference kept by `record_intensity`), each
inlier also adds the intensity residual r_I = I_ref(q) - I_live against the previous frame's
intensity seen from the model camera, weighted by photometric_weight_m^2 (shaders/include/
icp_terms.glsl): ElasticFusion's joint geometric and photometric cost, in one reduction.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from .camera import Intrinsics
from .checks import check_positive
from .config import FusionConfig
from .se3 import check_rigid, exp_se3, orthonormalize
from .tracking.degeneracy import ConstrainedSolve, solve_constrained
from .tracking.health import rotation_angle_deg

UPPER = np.triu_indices(6)
ICP_TERMS = 32
_DEFAULTS = FusionConfig()  # the constructor's defaults are FusionConfig's


@dataclass(frozen=True)
class NormalEquations:
    """One reduction: A = J^T J (6, 6), b = J^T r (6,), float64 (photometric term included); sum_r2
    in m^2 (point-to-plane); counts of pixels; photometric_r2 (intensity^2) over photometric_pixels."""

    A: np.ndarray
    b: np.ndarray
    sum_r2: float
    inliers: int
    valid_live: int
    photometric_r2: float = 0.0
    photometric_pixels: int = 0


@dataclass(frozen=True)
class IcpStep:
    """One ICP reduction: its pyramid level, the inliers and valid live pixels it associated,
    their RMS point-to-plane residual in metres (before that iteration's increment), and the pixels
    of its photometric term (0 without one)."""

    level: int
    inliers: int
    valid_live: int
    rms_residual_m: float
    photometric_pixels: int = 0


@dataclass(frozen=True)
class IcpResult:
    """Outcome and health of one `ICP.track` call.

    T_world_cam: (4, 4) float64 estimated live camera pose.
    inliers: associated pixels in the last evaluated iteration (the finest level iterated).
    inlier_ratio: inliers / valid live pixels of that level (0 when there are none).
    rms_residual_m: RMS point-to-plane residual of those inliers (0 when there are none).
    condition_number: largest over smallest eigenvalue of the unit-free J^T J in that iteration
        (vkfusion.tracking.degeneracy; inf when singular).
    update_norm: Euclidean norm of the last increment (wx, wy, wz, tx, ty, tz) in rad and m.
    iterations: reductions run over all levels.
    singular: a solve had fewer than 6 inliers, was non-finite or constrained no direction;
        tracking stopped there and T_world_cam is the estimate before that solve. The health
        fields then come from that (possibly coarser) level.
    weak_directions: (k, 6) unit directions of the unit-free system that the geometry of the last
        iteration constrained weakly or not at all (ConstrainedSolve.weak_directions, weakest
        first); free_directions: how many of them (the first) it did not constrain: along those the
        pose stayed at T_world_cam_init, the motion prior. degenerate: k > 0.
    length_scale_m: the lever arm that makes rotations unit-free in that iteration.
    normal_matrix: (6, 6) J^T J of that iteration (zeros before any); centre_w: (3,) the rotation
        centre of its increment (the model camera centre, world): with rms_residual_m, the
        information of the pose (vkfusion.tracking.pose_graph.icp_information).
    stage_ms: GPU milliseconds of the ICP stages (pyramid and reductions) summed over iterations.
    steps: every reduction in order (IcpStep), for reports.
    photometric_pixels: pixels of the photometric term in that iteration (0 when it was off).
    """

    T_world_cam: np.ndarray
    inliers: int
    inlier_ratio: float
    rms_residual_m: float
    condition_number: float
    update_norm: float
    iterations: int
    singular: bool
    stage_ms: float
    steps: tuple[IcpStep, ...] = ()
    weak_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    free_directions: int = 0
    length_scale_m: float = float("nan")
    normal_matrix: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    centre_w: np.ndarray = field(default_factory=lambda: np.zeros(3))
    photometric_pixels: int = 0

    @property
    def degenerate(self) -> bool:
        return len(self.weak_directions) > 0


def rms_residual_m(eq: NormalEquations) -> float:
    """RMS point-to-plane residual of a reduction's inliers in metres (0 when there are none)."""
    return float(np.sqrt(max(eq.sum_r2, 0.0) / eq.inliers)) if eq.inliers else 0.0


def unpack_terms(terms: np.ndarray) -> NormalEquations:
    """Normal equations from the 32-float reduction result (layout in shaders/include/icp_terms.glsl)."""
    t = np.asarray(terms, np.float64)
    if t.shape != (ICP_TERMS,):
        raise ValueError(f"terms must have shape ({ICP_TERMS},), got {t.shape}")
    A = np.zeros((6, 6))
    A[UPPER] = t[:21]
    A = A + np.triu(A, 1).T
    return NormalEquations(A, t[21:27].copy(), float(t[27]), int(round(t[28])), int(round(t[29])), float(t[30]),
                           int(round(t[31])))


def solve_increment(eq: NormalEquations, degeneracy_ratio: float, weak_ratio: float = 0.0) -> ConstrainedSolve:
    """The increment of one reduction, solved in float64 in the directions the geometry
    constrains (vkfusion.tracking.degeneracy.solve_constrained; x None when singular)."""
    return solve_constrained(eq.A, eq.b, eq.inliers, degeneracy_ratio, weak_ratio)


def apply_increment(T_est: np.ndarray, x: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Tr(centre) exp_se3(x) Tr(-centre) T_est, rotation re-orthonormalised."""
    shift = np.eye(4)
    shift[:3, 3] = centre
    unshift = np.eye(4)
    unshift[:3, 3] = -np.asarray(centre, np.float64)
    T = shift @ exp_se3(x) @ unshift @ T_est
    T[:3, :3] = orthonormalize(T[:3, :3])
    return T


def pack_map(name: str, points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) float32 NaN-invalid map -> (H, W, 4) float32 GPU layout (w = 1 valid, all 0 invalid)."""
    points = np.asarray(points)
    if points.shape != (*shape, 3):
        raise ValueError(f"{name} must have shape {(*shape, 3)}, got {points.shape}")
    if points.dtype != np.float32:
        raise ValueError(f"{name} must be float32, got {points.dtype}")
    ok = np.all(np.isfinite(points), axis=-1)
    out = np.zeros((*shape, 4), np.float32)
    out[ok, :3] = points[ok]
    out[ok, 3] = 1.0
    return out


@dataclass
class _Health:
    eq: Optional[NormalEquations] = None
    solve: Optional[ConstrainedSolve] = None
    update_norm: float = 0.0


class ICP:
    """Coarse-to-fine frame-to-model ICP on the GPU.

    intrinsics: level-0 camera of the live and model maps; level l uses intrinsics.scaled(l) and
        maps of max(1, W >> l) x max(1, H >> l) pixels.
    Defaults are FusionConfig's (pyramid_levels, icp_*).
    iterations: per level, finest first (KinectFusion: (10, 5, 4)); the coarsest level runs first.
    distance_threshold_m / angle_threshold_deg: association rejects |v_w - v_model| above the
        distance or an angle between n_w and n_model above the angle.
    min_rotation_rad / min_translation_m: a level stops once an increment is below both.
    degeneracy_ratio: directions of the unit-free J^T J whose eigenvalue is below this share of
        the largest are left at the start pose (vkfusion.tracking.degeneracy): a single plane
        leaves 3 of 6 there. weak_ratio: directions below this share are reported weak.
    downsample_max_spread_m: model (and track_arrays live) pyramid rule, see icp_downsample.comp.
    device: index, name, Context or None (vkfusion.engine.default_context).
    use_subgroups: False forces the shared-memory reduction even where subgroups are available.
    noise_weights: weight each correspondence by sigma(1 m)^2 / var(r), the variance of its
        point-to-plane residual under the axial (0.0012 + 0.0019 (z - 0.4)^2 m) and lateral
        (0.8 px of 585) depth noise of the live point (vkfusion.reference.icp.noise_weight): far
        points count less, surfaces seen obliquely more; False gives the paper's unweighted sums.
    model_level: pyramid level of the model maps handed to `track` (0 = full resolution). Finer
        live levels associate each pixel with the model pixel it falls in (p >> (model_level - l));
        coarser model levels are downsampled from it. A half-resolution prediction (1) costs a
        quarter of the raycast.
    photometric: add the photometric term where `record_intensity` kept a reference intensity and
        gave the live one, and the model maps were predicted from the previous frame's pose (the
        frame-to-model step; relocalisation and loop verification against other poses go without);
        photometric_weight_m: the point-to-plane residual (m) an intensity difference of 1 counts
        as; max_intensity_difference: larger intensity residuals are left out; intensity_huber:
        at the finest level iterated, larger ones are weighed down as Huber's kernel weighs them
        (`huber_at`); band_levels: each level's intensity structure coarser than blocks of
        2^band_levels of its pixels is removed before frames are compared (shading that moves
        with the camera, exposure offsets).
    reference_max_m / reference_max_deg: the reference intensity is an earlier frame's, kept while
        the previous frame's pose lies within both of its pose, replaced by the previous frame's
        once it does not (0: the previous frame's every frame).
    """

    def __init__(self, intrinsics: Intrinsics, levels: int = _DEFAULTS.pyramid_levels,
                 iterations: Sequence[int] = _DEFAULTS.icp_iterations,
                 distance_threshold_m: float = _DEFAULTS.icp_distance_threshold_m,
                 angle_threshold_deg: float = _DEFAULTS.icp_angle_threshold_deg,
                 min_rotation_rad: float = _DEFAULTS.icp_min_rotation_rad,
                 min_translation_m: float = _DEFAULTS.icp_min_translation_m,
                 degeneracy_ratio: float = _DEFAULTS.icp_degeneracy_ratio,
                 weak_ratio: float = _DEFAULTS.icp_weak_ratio,
                 downsample_max_spread_m: float = _DEFAULTS.icp_downsample_max_spread_m,
                 device=None, use_subgroups: bool = True, noise_weights: bool = _DEFAULTS.icp_noise_weights,
                 model_level: int = 0, photometric: bool = _DEFAULTS.icp_photometric,
                 photometric_weight_m: float = _DEFAULTS.icp_photometric_weight_m,
                 max_intensity_difference: float = _DEFAULTS.icp_max_intensity_difference,
                 intensity_huber: float = _DEFAULTS.icp_intensity_huber,
                 band_levels: int = _DEFAULTS.icp_intensity_band_levels,
                 reference_max_m: float = _DEFAULTS.icp_photometric_reference_max_m,
                 reference_max_deg: float = _DEFAULTS.icp_photometric_reference_max_deg) -> None:
        from . import _native
        from .engine import Buffer, CommandStream, default_context

        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics must be an Intrinsics, got {type(intrinsics).__name__}")
        if int(levels) != levels or not 1 <= levels <= 8:
            raise ValueError(f"levels must be an integer in 1..8, got {levels!r}")
        iterations = tuple(iterations)
        if len(iterations) != levels or any(int(i) != i or i < 0 for i in iterations) or sum(iterations) == 0:
            raise ValueError(f"iterations must be {levels} non-negative integers, not all 0, got {iterations!r}")
        angle = check_positive("angle_threshold_deg", angle_threshold_deg)
        if angle > 180.0:
            raise ValueError(f"angle_threshold_deg must be <= 180, got {angle!r}")
        if int(model_level) != model_level or not 0 <= model_level < levels:
            raise ValueError(f"model_level must be an integer in 0..{levels - 1}, got {model_level!r}")
        self.intrinsics = intrinsics
        self.levels = int(levels)
        self.model_level = int(model_level)
        self.iterations = tuple(int(i) for i in iterations)
        self._iterated_levels = [l for l, n in enumerate(self.iterations) if n > 0]
        self.distance_threshold_m = check_positive("distance_threshold_m", distance_threshold_m)
        self.angle_threshold_deg = angle
        self.min_rotation_rad = check_positive("min_rotation_rad", min_rotation_rad)
        self.min_translation_m = check_positive("min_translation_m", min_translation_m)
        for name, ratio in (("degeneracy_ratio", degeneracy_ratio), ("weak_ratio", weak_ratio)):
            if not 0.0 <= ratio < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {ratio!r}")
        self.degeneracy_ratio = float(degeneracy_ratio)
        self.weak_ratio = float(weak_ratio)
        self.downsample_max_spread_m = check_positive("downsample_max_spread_m", downsample_max_spread_m)
        self.context = default_context(device)
        self.noise_weights = bool(noise_weights)
        self.photometric = bool(photometric)
        self.photometric_weight_m = check_positive("photometric_weight_m", photometric_weight_m)
        self.max_intensity_difference = check_positive("max_intensity_difference", max_intensity_difference)
        if self.max_intensity_difference > 1.0:
            raise ValueError(f"max_intensity_difference must be <= 1, got {max_intensity_difference!r}")
        self.intensity_huber = check_positive("intensity_huber", intensity_huber)
        if int(band_levels) != band_levels or not 1 <= band_levels <= 8:
            raise ValueError(f"band_levels must be an integer in 1..8, got {band_levels!r}")
        self.band_levels = int(band_levels)
        for name, limit in (("reference_max_m", reference_max_m), ("reference_max_deg", reference_max_deg)):
            if not (limit >= 0.0 and np.isfinite(limit)):
                raise ValueError(f"{name} must be finite and >= 0, got {limit!r}")
        self.reference_max_m, self.reference_max_deg = float(reference_max_m), float(reference_max_deg)
        self._native = _native.Icp(self.context, intrinsics.width, intrinsics.height, self.levels, use_subgroups,
                                   self.noise_weights, self.model_level,
                                   self.photometric_weight_m if self.photometric else 0.0,
                                   self.max_intensity_difference, self.band_levels)
        self._has_live_intensity = False
        self._T_reference: Optional[np.ndarray] = None  # pose of the reference intensity, None = none
        self._T_previous: Optional[np.ndarray] = None  # the previous frame's pose, as record_intensity was given it
        self._stream = CommandStream(self.context, max_dispatches=32, max_stages=8)
        self._level_intr = [intrinsics.scaled(l) for l in range(self.levels)]
        self._sizes = [tuple(self._native.level_size(l)) for l in range(self.levels)]
        self._gpu_ms = 0.0

        def new(level: int, what: str):
            return Buffer(self.context, self._bytes(level), "device", f"ICP {what} level {level}")

        self._live_v = [new(l, "live vertex") for l in range(self.levels)]
        self._live_n = [new(l, "live normal") for l in range(self.levels)]
        m = self.model_level
        self._model_v, self._model_n = new(m, "model vertex"), new(m, "model normal")
        self._prev_v, self._prev_n = new(m, "previous-frame world vertex"), new(m, "previous-frame world normal")

    @property
    def uses_subgroups(self) -> bool:
        return self._native.uses_subgroups

    def level_size(self, level: int) -> tuple[int, int]:
        """(width, height) of pyramid level `level`."""
        return self._sizes[level]

    def _bytes(self, level: int) -> int:
        w, h = self._native.level_size(level)
        return w * h * 16

    # -- public tracking entry points -------------------------------------------------------------

    def track(self, live_vertex_maps, live_normal_maps, model_vertex_map, model_normal_map,
              T_world_cam_init: np.ndarray, T_world_cam_model: np.ndarray) -> IcpResult:
        """Estimate the live camera pose against a world-frame model prediction.

        live_vertex_maps / live_normal_maps: `levels` Buffers each (level l: max(1, W >> l) x
            max(1, H >> l) vec4, camera frame of the live frame, w = 1 valid / w = 0 invalid).
        model_vertex_map / model_normal_map: Buffers of level `model_level` (vec4, world frame,
            same rule), e.g. the raycast from T_world_cam_model at that level's intrinsics; coarser
            levels are downsampled here.
        T_world_cam_init: (4, 4) rigid start estimate; T_world_cam_model: (4, 4) rigid pose the
            model maps were rendered from.
        """
        self._check_buffers(live_vertex_maps, live_normal_maps, model_vertex_map, model_normal_map)
        T_init = check_rigid("T_world_cam_init", T_world_cam_init)
        T_model = check_rigid("T_world_cam_model", T_world_cam_model)

        def prefix(stream):
            self._native.record_model_pyramid(stream, model_vertex_map, model_normal_map,
                                              self.downsample_max_spread_m)

        return self._run(list(live_vertex_maps), list(live_normal_maps), T_init, T_model, prefix)

    def track_frame_to_frame(self, live_vertex_maps, live_normal_maps, previous_vertex_map,
                             previous_normal_map, T_world_cam_previous: np.ndarray,
                             T_world_cam_init: Optional[np.ndarray] = None) -> IcpResult:
        """Frame-to-frame ICP: associate against the previous frame's camera-frame maps.

        previous_vertex_map / previous_normal_map: level-`model_level` Buffers (camera frame of the previous
            frame, vec4 w = 1 valid), moved to world with T_world_cam_previous (icp_transform) into
            buffers owned here. T_world_cam_init defaults to T_world_cam_previous.
        """
        self._check_buffers(live_vertex_maps, live_normal_maps, previous_vertex_map, previous_normal_map)
        T_prev = check_rigid("T_world_cam_previous", T_world_cam_previous)
        T_init = T_prev if T_world_cam_init is None else check_rigid("T_world_cam_init", T_world_cam_init)
        w, h = self._sizes[self.model_level]

        def prefix(stream):
            stream.begin_stage("icp_pyramid")
            self._native.record_transform(stream, previous_vertex_map, previous_normal_map, T_prev, w * h,
                                          self._prev_v, self._prev_n)
            stream.barrier()
            self._native.record_model_pyramid(stream, self._prev_v, self._prev_n, self.downsample_max_spread_m)

        return self._run(list(live_vertex_maps), list(live_normal_maps), T_init, T_prev, prefix)

    def track_arrays(self, live_vertex, live_normal, model_vertex: np.ndarray, model_normal: np.ndarray,
                     T_world_cam_init: np.ndarray, T_world_cam_model: np.ndarray) -> IcpResult:
        """`track` on numpy maps: `upload_live(live_vertex, live_normal)` and
        `upload_model(model_vertex, model_normal)`, then `track`."""
        live = self.upload_live(live_vertex, live_normal)
        model = self.upload_model(model_vertex, model_normal)
        return self.track(*live, *model, T_world_cam_init, T_world_cam_model)

    def upload_live(self, live_vertex, live_normal):
        """Upload a live pyramid into buffers owned here; returns (vertex Buffers, normal Buffers).

        live_vertex / live_normal: (H, W, 3) float32 camera-frame level-0 maps (the pyramid is then
            built with icp_downsample), or lists of `levels` such arrays (level l: max(1, H >> l) x
            max(1, W >> l)). Invalid pixels are NaN (any non-finite component).
        """
        if isinstance(live_vertex, (list, tuple)) != isinstance(live_normal, (list, tuple)):
            raise ValueError("live_vertex and live_normal must both be arrays or both be lists")
        if isinstance(live_vertex, (list, tuple)):
            self._upload_pyramid(live_vertex, live_normal)
        else:
            self._upload(self._live_v[0], "live_vertex", live_vertex, 0)
            self._upload(self._live_n[0], "live_normal", live_normal, 0)
            self._downsample_live()
        return list(self._live_v), list(self._live_n)

    def upload_model(self, model_vertex: np.ndarray, model_normal: np.ndarray):
        """Upload (H, W, 3) float32 world-frame model maps of level `model_level` (NaN invalid)
        into buffers owned here; returns (vertex Buffer, normal Buffer)."""
        self._upload(self._model_v, "model_vertex", model_vertex, self.model_level)
        self._upload(self._model_n, "model_normal", model_normal, self.model_level)
        return self._model_v, self._model_n

    # -- the photometric term's intensity ---------------------------------------------------------------

    @property
    def T_world_cam_reference(self) -> Optional[np.ndarray]:
        """The pose the reference intensity was seen from (None: no reference)."""
        return self._T_reference

    def record_intensity(self, stream, colour, T_world_cam_previous: Optional[np.ndarray]) -> None:
        """Record the intensity maps of a new frame into `stream` (nothing without the photometric term).

        T_world_cam_previous: the pose of the frame whose intensity the live maps hold, or None
            when there is none to keep (the previous frame was not tracked: the reference is
            dropped). The reference stays while that pose lies within reference_max_m and
            reference_max_deg of the reference's; otherwise the live maps become the reference,
            seen from that pose. colour: a Buffer of the new frame's packed RGBA8 colour (W x H
            uint32), or None when it has none (no photometric term this frame).
        """
        if not self.photometric:
            return
        T_prev = None if T_world_cam_previous is None else check_rigid("T_world_cam_previous", T_world_cam_previous)
        self._T_previous = None if T_prev is None else T_prev.copy()
        if T_prev is None:
            self._T_reference = None
        elif self._T_reference is None or not self._near_reference(T_prev):
            self._T_reference = T_prev.copy() if self._has_live_intensity else None
            if self._has_live_intensity:
                self._native.record_reference(stream, self._iterated_levels)
        self._has_live_intensity = colour is not None
        if colour is not None:
            stream.barrier()
            self._native.record_intensity(stream, colour, self._iterated_levels)

    def _near_reference(self, T_world_cam: np.ndarray) -> bool:
        T_ref = self._T_reference
        return (float(np.linalg.norm(T_world_cam[:3, 3] - T_ref[:3, 3])) <= self.reference_max_m
                and rotation_angle_deg(T_ref[:3, :3].T @ T_world_cam[:3, :3]) <= self.reference_max_deg)

    def forget_reference(self) -> None:
        """Drop the reference intensity (its pose belongs to a world that was corrected since)."""
        self._T_reference = None

    def set_intensity(self, live_rgb: Optional[np.ndarray], reference_rgb: Optional[np.ndarray] = None,
                      T_world_cam_reference: Optional[np.ndarray] = None) -> None:
        """Upload the intensity of numpy images for `track`: reference_rgb seen from
        T_world_cam_reference, then live_rgb ((H, W, 3) uint8 RGB of the level-0 size each, or None)."""
        from .engine import Buffer
        from .voxel_grid import pack_colors

        if not self.photometric:
            raise ValueError("set_intensity needs photometric=True")
        w, h = self._sizes[0]
        buf = Buffer(self.context, w * h * 4, "upload", "ICP test colour")
        for rgb, T in ((reference_rgb, None), (live_rgb, T_world_cam_reference)):
            if rgb is not None:
                rgb = np.asarray(rgb)
                if rgb.shape != (h, w, 3) or rgb.dtype != np.uint8:
                    raise ValueError(f"colour images must be ({h}, {w}, 3) uint8, got {rgb.dtype} {rgb.shape}")
                buf.upload(pack_colors(rgb))
            s = self._stream
            s.begin()
            self.record_intensity(s, buf if rgb is not None else None, T)
            s.submit()
            s.wait()

    # -- validation and uploads ---------------------------------------------------------------------

    def _check_buffers(self, live_v, live_n, model_v, model_n) -> None:
        from .engine import Buffer

        for name, maps in (("live_vertex_maps", live_v), ("live_normal_maps", live_n)):
            if not isinstance(maps, (list, tuple)) or len(maps) != self.levels:
                raise ValueError(f"{name} must be a list of {self.levels} Buffers")
            for l, buf in enumerate(maps):
                self._check_buffer(f"{name}[{l}]", buf, l, Buffer)
        self._check_buffer("model vertex map", model_v, self.model_level, Buffer)
        self._check_buffer("model normal map", model_n, self.model_level, Buffer)

    def _check_buffer(self, name: str, buf, level: int, buffer_type) -> None:
        if not isinstance(buf, buffer_type):
            raise ValueError(f"{name} must be a vkfusion Buffer, got {type(buf).__name__}")
        if buf.size < self._bytes(level):
            raise ValueError(f"{name} has {buf.size} bytes, level {level} needs {self._bytes(level)}")

    def _upload(self, buf, name: str, points: np.ndarray, level: int) -> None:
        w, h = self._sizes[level]
        buf.upload(pack_map(name, points, (h, w)))

    def _upload_pyramid(self, live_vertex, live_normal) -> None:
        if len(live_vertex) != self.levels or len(live_normal) != self.levels:
            raise ValueError(f"live_vertex and live_normal lists must have {self.levels} levels")
        for l in range(self.levels):
            self._upload(self._live_v[l], f"live_vertex[{l}]", live_vertex[l], l)
            self._upload(self._live_n[l], f"live_normal[{l}]", live_normal[l], l)

    def _downsample_live(self) -> None:
        s = self._stream
        s.begin()
        for l in range(1, self.levels):
            w, h = self._sizes[l - 1]
            s.barrier()
            self._native.record_downsample(s, self._live_v[l - 1], self._live_n[l - 1], w, h, self._live_v[l],
                                           self._live_n[l], self.downsample_max_spread_m)
        s.submit()
        s.wait()

    # -- iterations -----------------------------------------------------------------------------------

    def _reduce(self, level: int, live_v, live_n, T_est, T_model, prefix, photometric: bool) -> NormalEquations:
        T_ref = self._T_reference if photometric else T_model
        s = self._stream
        s.begin()
        if prefix is not None:
            prefix(s)
            s.barrier()
        self._native.record_reduce(s, level, live_v, live_n, T_est, T_model, T_ref, self._level_intr[level].as_array(),
                                   self.distance_threshold_m, self.angle_threshold_deg, photometric,
                                   self.huber_at(level))
        s.submit()
        s.wait()
        self._gpu_ms += sum(s.stage_ms.values())
        return unpack_terms(self._native.read_result())

    def huber_at(self, level: int) -> float:
        """Huber's threshold of the intensity residual at `level`: intensity_huber at the finest
        level ICP iterates at, 1 (no kernel) at the coarser ones, which keep the wide reach of the
        plain sum of squares (a kernel there lost frames the prior cannot predict)."""
        return self.intensity_huber if level == self._iterated_levels[0] else 1.0

    def _photometric_with(self, T_model: np.ndarray) -> bool:
        """The photometric term applies: a live intensity, a reference, and model maps predicted
        from the previous frame's pose."""
        T_prev = self._T_previous
        return (self.photometric and self._has_live_intensity and self._T_reference is not None
                and T_prev is not None and np.allclose(T_prev, T_model, rtol=0.0, atol=1e-9))

    def _run(self, live_v, live_n, T_init, T_model, prefix) -> IcpResult:
        self._gpu_ms = 0.0
        T, health, count, singular = T_init.copy(), _Health(), 0, False
        centre = T_model[:3, 3]
        photometric = self._photometric_with(T_model)
        steps = []
        for level in reversed(range(self.levels)):
            for _ in range(self.iterations[level]):
                eq = self._reduce(level, live_v[level], live_n[level], T, T_model, prefix, photometric)
                prefix, count = None, count + 1
                steps.append(IcpStep(level, eq.inliers, eq.valid_live, rms_residual_m(eq), eq.photometric_pixels))
                solve = solve_increment(eq, self.degeneracy_ratio, self.weak_ratio)
                x = solve.x
                health = _Health(eq, solve, health.update_norm if x is None else float(np.linalg.norm(x)))
                if x is None:
                    singular = True
                    break
                T = apply_increment(T, x, centre)
                if np.linalg.norm(x[:3]) < self.min_rotation_rad and np.linalg.norm(x[3:]) < self.min_translation_m:
                    break
            if singular:
                break
        return self._result(T, health, count, singular, tuple(steps), centre)

    def _result(self, T, health: _Health, count: int, singular: bool, steps: tuple, centre) -> IcpResult:
        eq, solve = health.eq, health.solve
        inliers = eq.inliers if eq else 0
        valid = eq.valid_live if eq else 0
        return IcpResult(
            T_world_cam=T,
            inliers=inliers,
            inlier_ratio=inliers / valid if valid else 0.0,
            rms_residual_m=rms_residual_m(eq) if eq else 0.0,
            condition_number=solve.condition_number if solve else float("inf"),
            update_norm=health.update_norm,
            iterations=count,
            singular=singular,
            stage_ms=self._gpu_ms,
            steps=steps,
            weak_directions=solve.weak_directions if solve else np.eye(6),
            free_directions=solve.free_directions if solve else 6,
            length_scale_m=solve.length_scale_m if solve else float("nan"),
            normal_matrix=eq.A if eq else np.zeros((6, 6)),
            centre_w=np.array(centre, np.float64),
            photometric_pixels=eq.photometric_pixels if eq else 0,
        )
