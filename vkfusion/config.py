"""FusionConfig: every tunable of the KinectFusion pipeline, in metres, pixels and degrees."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Optional


def _triple(name: str, value: Any, kind: type) -> tuple:
    if isinstance(value, (int, float)):
        value = (value, value, value)
    value = tuple(value)
    if len(value) != 3:
        raise ValueError(f"FusionConfig.{name} must be one number or three, got {value!r}")
    return tuple(kind(v) for v in value)


PREDICTION_MIN_WIDTH_PX = 160  # automatic prediction_level: the prediction stays at least this wide
MAPS = ("sparse", "dense")
# Sparse map voxel edge; why 1 cm: README, "Default voxel size" (speed and mesh quality measured).
DEFAULT_VOXEL_SIZE_M = 0.01  # (a dense map given only its resolution or size takes 384 voxels)
DENSE_DEFAULT_RESOLUTION = 384  # dense map: voxels per axis unless the size and voxel size say otherwise
# dense map: box edge when neither its voxel size nor its size is given. It reaches the default
# depth_max_m (4 m) in front of the first camera: a 3 m box lost 49 of SUN3D fragment 1's 50 frames,
# whose walls stand 3-4.5 m away. 4 m / 384 = 1.04 cm voxels, near the sparse map's 1 cm.
DENSE_DEFAULT_SIZE_M = 4.0
TRUNCATION_VOXELS = 4.0  # default truncation: this many voxels ...
MIN_TRUNCATION_M = 0.025  # ... and at least this (depth noise of a Kinect-class sensor at 2-3 m)
DEFAULT_MAX_WEIGHT = 128.0  # cap of the running TSDF weight
DEFAULT_INITIAL_BLOCKS = 8192  # sparse map: pool capacity (blocks) at construction and after reset; it grows
MAX_VOXEL_SIZE_M = 0.5  # larger voxels cannot resolve a depth camera's surfaces: FusionConfig refuses them
MIN_TRUNCATION_VOXELS = 2.0  # a truncation under this many voxels lets the surface fall between voxels
MAX_ICP_ITERATIONS = 100  # per pyramid level: ICP converges in far fewer; more only stalls a frame that does not
# Sparse map device memory budget when FusionConfig.map_budget_mb is None: this share of the
# device's largest device-local memory heap, at most DEFAULT_MAP_BUDGET_CAP_MB.
DEFAULT_MAP_BUDGET_SHARE = 0.25
DEFAULT_MAP_BUDGET_CAP_MB = 2048
DENSE_ONLY = ("volume_resolution", "volume_size_m", "volume_origin_m", "volume_near_m")


def default_truncation_m(voxel_size_m: float) -> float:
    """The TSDF truncation used when none is given: TRUNCATION_VOXELS voxels, at least MIN_TRUNCATION_M."""
    return max(TRUNCATION_VOXELS * voxel_size_m, MIN_TRUNCATION_M)


def default_map_budget_mb(device_local_heap_bytes: int) -> float:
    """The sparse map's device memory budget (MiB) when none is given: DEFAULT_MAP_BUDGET_SHARE of
    the device's largest device-local heap, at most DEFAULT_MAP_BUDGET_CAP_MB."""
    return min(DEFAULT_MAP_BUDGET_SHARE * device_local_heap_bytes / 2**20, float(DEFAULT_MAP_BUDGET_CAP_MB))


def dense_geometry(resolution, size_m, voxel_size_m) -> tuple[tuple, tuple, float]:
    """(resolution, size_m, voxel_size_m) of a dense box from any of them (None = not given):
    the missing ones follow from the given ones, resolution first defaulting to
    DENSE_DEFAULT_RESOLUTION and size to DENSE_DEFAULT_SIZE_M. ValueError when all three are given
    and disagree, or when the voxels would not be cubic."""
    if voxel_size_m is not None and not (voxel_size_m > 0 and math.isfinite(voxel_size_m)):
        raise ValueError(f"FusionConfig: voxel_size_m must be a positive number of metres, got {voxel_size_m}")
    res = None if resolution is None else _triple("volume_resolution", resolution, int)
    size = None if size_m is None else _triple("volume_size_m", size_m, float)
    if size is not None and not all(s > 0 and math.isfinite(s) for s in size):
        raise ValueError(f"FusionConfig: volume_size_m must be positive, got {size}")
    if res is not None and size is not None and voxel_size_m is not None:
        if any(abs(s / r - voxel_size_m) > 1e-6 * voxel_size_m for r, s in zip(res, size)):
            raise ValueError(f"FusionConfig: volume_resolution {res}, volume_size_m {size} and voxel_size_m "
                             f"{voxel_size_m} disagree (size = resolution x voxel size)")
    if res is None:
        res = (tuple(max(2, round(s / voxel_size_m)) for s in size) if size is not None and voxel_size_m
               else (DENSE_DEFAULT_RESOLUTION,) * 3)
    if size is None:
        v = voxel_size_m if voxel_size_m is not None else DENSE_DEFAULT_SIZE_M / res[0]
        size = tuple(r * v for r in res)
    voxels = [s / r for s, r in zip(size, res)]
    if max(voxels) - min(voxels) > 1e-6 * max(voxels):
        raise ValueError(f"FusionConfig: voxels must be cubic: volume_size_m / volume_resolution = {voxels}; "
                         f"give a cubic size, or the voxel size with the size")
    return res, size, voxels[0]


@dataclass(frozen=True)
class HealthThresholds:
    """When a frame counts as tracked; any failed test marks it lost (not integrated)."""

    min_inlier_ratio: float = 0.15  # inliers / valid live pixels at the finest level
    min_inliers: int = 300  # absolute number of inlier correspondences at the finest level
    max_rms_residual_m: float = 0.03  # RMS point-to-plane residual of the last iteration
    max_free_directions: int = 3  # more directions unconstrained by the geometry (a plane: 3) and the frame is lost
    max_translation_step_m: float = 0.15  # jump between consecutive tracked poses
    max_rotation_step_deg: float = 20.0
    # a frame re-acquired or relocalised after lost ones needs this share of the median inlier ratio
    # of the last tracked frames: a wide search can settle on the wrong wall of a room with fewer inliers
    min_reacquire_inlier_share: float = 0.5
    recent_frames: int = 10  # tracked frames whose inlier ratios make that median
    # a tracked frame with less than this share of that median is checked (a second ICP start, features)
    doubt_inlier_share: float = 0.7
    # a step (per source frame) beyond plausible_step_factor times the largest of the last
    # plausible_window_s plus a floor is checked (features, a second ICP start) before it is accepted
    plausible_step_factor: float = 2.0
    plausible_step_floor_m: float = 0.01
    plausible_step_floor_deg: float = 1.0
    plausible_window_s: float = 1.0
    # without features, such a step is confirmed when a re-acquisition from the last good pose ends within both of these
    starts_agreement_m: float = 0.01
    starts_agreement_deg: float = 0.5

    def __post_init__(self) -> None:
        shares = (self.min_inlier_ratio, self.min_reacquire_inlier_share, self.doubt_inlier_share)
        if not all(0.0 <= x <= 1.0 for x in shares):
            raise ValueError("HealthThresholds: min_inlier_ratio, min_reacquire_inlier_share and doubt_inlier_share "
                             "must be in [0, 1]")
        if not (0 <= self.min_inliers <= 100_000_000 and 0 <= self.max_free_directions <= 6
                and 1 <= self.recent_frames <= 10_000):
            raise ValueError("HealthThresholds: need 0 <= min_inliers <= 1e8, 0 <= max_free_directions <= 6, "
                             "1 <= recent_frames <= 10000")
        positive = (self.max_rms_residual_m, self.max_translation_step_m, self.max_rotation_step_deg,
                    self.plausible_window_s, self.starts_agreement_m, self.starts_agreement_deg)
        if min(positive) <= 0 or self.plausible_step_factor < 1 or min(self.plausible_step_floor_m,
                                                                      self.plausible_step_floor_deg) < 0:
            raise ValueError("HealthThresholds: the residual, step limits, window and agreements must be positive, "
                             "plausible_step_factor >= 1 and the floors >= 0")


@dataclass(frozen=True)
class FeatureConfig:
    """Sparse features beside ICP on frames with registered colour (vkfusion.tracking.features):
    ORB keypoints matched to the last tracked frame's, a RANSAC PnP pose for ICP's start and check."""

    enabled: bool = True
    max_features: int = 1000  # ORB keypoints per frame
    match_ratio: float = 0.8  # Lowe's ratio test on Hamming distances
    ransac_reprojection_px: float = 3.0  # PnP inlier tolerance
    ransac_iterations: int = 200
    min_inliers: int = 30  # a fit with fewer inliers says nothing
    # the features' pose this close to the motion prior: ICP starts from the prior, else from the features
    prior_agreement_m: float = 0.02
    prior_agreement_deg: float = 1.5
    # ICP's pose this far from the features' (either bound) is not tracked; a fit with fewer than
    # agreement_inliers inliers is less sure of itself: its bounds grow by sqrt(agreement_inliers / inliers)
    icp_agreement_m: float = 0.05
    icp_agreement_deg: float = 3.0
    agreement_inliers: int = 100

    def __post_init__(self) -> None:
        if not (1 <= self.max_features <= 100_000 and 0 < self.match_ratio <= 1 and self.ransac_reprojection_px > 0
                and 1 <= self.ransac_iterations <= 100_000 and 4 <= self.min_inliers <= self.agreement_inliers):
            raise ValueError("FeatureConfig: need 1 <= max_features <= 100000, 0 < match_ratio <= 1, "
                             "ransac_reprojection_px > 0, 1 <= ransac_iterations <= 100000, "
                             "4 <= min_inliers <= agreement_inliers")
        if min(self.prior_agreement_m, self.prior_agreement_deg, self.icp_agreement_m, self.icp_agreement_deg) <= 0:
            raise ValueError("FeatureConfig: agreement bounds must be positive")


@dataclass(frozen=True)
class RelocalisationConfig:
    """Keyframes for finding the camera again after tracking is lost (vkfusion.tracking.relocalisation)."""

    enabled: bool = True  # keep keyframes while tracking holds and try their poses when it is lost
    keyframe_translation_m: float = 0.15  # a tracked frame this far from every keyframe ...
    keyframe_rotation_deg: float = 10.0  # ... or turned this far from each near one becomes a keyframe
    max_keyframes: int = 5000  # at most this many (each holds a fern code and a pose: about 1 kB)
    code_width_cells: int = 40  # fern image: depth averaged over cells, this many across (640 px: 16 px cells)
    ferns: int = 500  # ferns per code
    fern_bits: int = 4  # binary depth tests per fern
    min_valid_fraction: float = 0.2  # frames with less valid coarse depth are not encoded
    candidates: int = 3  # keyframes tried per lost frame, nearest code first
    max_dissimilarity: float = 0.6  # share of differing ferns beyond which a keyframe is not tried
    seed: int = 0  # of the random ferns

    def __post_init__(self) -> None:
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise ValueError(f"RelocalisationConfig: {what}")

        need(self.keyframe_translation_m > 0 and self.keyframe_rotation_deg > 0, "keyframe spacing must be positive")
        need(1 <= self.max_keyframes <= 1_000_000 and 1 <= self.candidates <= 100,
             "max_keyframes must be in 1..1000000 and candidates in 1..100")
        need(1 <= self.code_width_cells <= 640 and 1 <= self.ferns <= 100_000,
             "code_width_cells must be in 1..640 and ferns in 1..100000")
        need(1 <= self.fern_bits <= 16, f"fern_bits must be 1..16, got {self.fern_bits}")
        need(0.0 <= self.min_valid_fraction <= 1.0 and 0.0 <= self.max_dissimilarity <= 1.0,
             "min_valid_fraction and max_dissimilarity must be in [0, 1]")


@dataclass(frozen=True)
class LoopClosureConfig:
    """Closing loops over the relocalisation keyframes and re-fusing the map (vkfusion.tracking.loop_closure)."""

    enabled: bool = True  # look for revisits at new keyframes (needs relocalisation's keyframes)
    min_keyframes_apart: int = 30  # a match must be at least this many keyframes older than the new one
    # keyframes whose fern codes are at most this far from the frame's, and whose poses are within
    # what tracking could have drifted since them (max_drift_share), are verified with ICP against
    # their stored depth ...
    max_dissimilarity: float = 0.35
    verify_candidates: int = 3  # ... at most this many per try, most similar first (rooms look alike)
    min_frames_between_tries: int = 15  # a try at most once per this many tracked frames
    min_frames_between_loops: int = 300  # and none this many frames after a loop closed (a re-fusion of every frame)
    min_correction_m: float = 0.02  # a verified match that moves the camera less than both of these ...
    min_correction_deg: float = 1.0  # ... changes nothing: tracking already agrees with the old map
    # a match that would move the camera by more than this share of the path since the matched
    # keyframe (metres walked, degrees turned) is not a drift to correct: a look-alike place (and
    # keyframes farther than that from the tracked pose are not tried)
    max_drift_share: float = 0.1
    store_level: int = 1  # pyramid level of the depth (and colour) kept per fused frame for re-fusion
    # an odometry edge's information is its keyframe's ICP information times this, over the frames
    # since the previous keyframe: one frame's ICP is far surer of itself than of the drift tracking
    # accumulates between keyframes, which a loop edge (one ICP against the old map) corrects
    odometry_information_scale: float = 1e-3

    def __post_init__(self) -> None:
        if (self.min_keyframes_apart < 1 or self.min_frames_between_tries < 1 or self.min_frames_between_loops < 1
                or not 1 <= self.verify_candidates <= 100):
            raise ValueError("LoopClosureConfig: min_keyframes_apart and the frames between tries and loops must be "
                             ">= 1, verify_candidates in 1..100")
        if not 0.0 <= self.max_dissimilarity <= 1.0:
            raise ValueError("LoopClosureConfig: max_dissimilarity must be in [0, 1]")
        if self.min_correction_m < 0 or self.min_correction_deg < 0 or not 0 <= self.store_level <= 3:
            raise ValueError("LoopClosureConfig: corrections must be >= 0 and store_level in 0..3")
        if not 0 < self.max_drift_share <= 1:
            raise ValueError("LoopClosureConfig: max_drift_share must be in (0, 1]")
        if not 0 < self.odometry_information_scale <= 1:
            raise ValueError("LoopClosureConfig: odometry_information_scale must be in (0, 1]")


@dataclass(frozen=True)
class FusionConfig:
    """Configuration of `vkfusion.KinectFusion`. All fields are validated on construction.

    The world frame is the first camera's frame. map "sparse" (the default) allocates voxel
    blocks wherever depth is observed: the scene has no edge within +-100 m of the first camera.
    map "dense" fuses into a fixed box (volume_* fields, dense only): volume_resolution,
    volume_size_m and voxel_size_m, any of them given, the others follow (resolution 384, size 4 m
    by default); unless volume_origin_m is given the box is centred on the first camera's optical
    axis with its near face volume_near_m in front of it. Resolved values are stored; `with_`
    re-resolves from the values originally given plus the changes.
    """

    map: str = "sparse"  # "sparse" (voxel blocks where depth is observed) or "dense" (a fixed box)
    voxel_size_m: Optional[float] = None  # voxel edge in metres; None = DEFAULT_VOXEL_SIZE_M (dense: from the box)
    volume_resolution: Optional[tuple[int, int, int]] = None  # dense: voxels per axis (at most 512^3 in all)
    volume_size_m: Optional[tuple[float, float, float]] = None  # dense: edge lengths of the box in metres
    volume_origin_m: Optional[tuple[float, float, float]] = None  # dense: world corner of voxel (0,0,0); None = auto
    volume_near_m: float = 0.0  # dense, auto placement: distance of the box's near face from the first camera
    truncation_m: Optional[float] = None  # TSDF truncation; None = default_truncation_m (4 voxels, at least 2.5 cm)
    max_weight: float = DEFAULT_MAX_WEIGHT  # cap of the running TSDF weight (larger = slower adaptation, less noise)
    weighting: str = "constant"  # per-observation weight: "constant" or "cos_depth"
    color: bool = True  # integrate colour when frames carry it
    map_budget_mb: Optional[float] = None  # sparse map: device memory cap (MiB); None = default_map_budget_mb
    depth_min_m: float = 0.2  # measurements nearer than this are invalid
    depth_max_m: float = 4.0  # measurements farther than this are invalid
    bilateral_radius_px: int = 3  # 7x7 window
    bilateral_sigma_space_px: float = 4.5
    bilateral_sigma_depth_m: float = 0.03
    pyramid_levels: int = 3
    icp_iterations: tuple[int, ...] = (0, 15, 4)  # most per level, finest first (the paper: 10, 5, 4; see docs/architecture.md)
    icp_distance_threshold_m: float = 0.1  # correspondence rejection distance
    icp_angle_threshold_deg: float = 20.0  # correspondence rejection normal angle
    icp_min_rotation_rad: float = 1e-4  # a level stops once an increment is below both of these
    icp_min_translation_m: float = 1e-4
    # directions of ICP's unit-free normal matrix whose eigenvalue share is below this are held at the
    # motion prior, below the second reported weak (state "degenerate"; vkfusion.tracking.degeneracy)
    icp_degeneracy_ratio: float = 3e-4
    icp_weak_ratio: float = 0.003
    icp_noise_weights: bool = True  # weight correspondences by 1 / variance of their residual under depth noise; False = the paper
    icp_downsample_max_spread_m: float = 0.05  # model pyramid: a 2x2 block spread wider than this is invalid
    # intensity residuals against the previous frame beside the point-to-plane ones on frames with
    # colour (vkfusion.icp, shaders/include/icp_terms.glsl); the weight is the point-to-plane residual
    # (m) that an intensity difference of 1 (black to white) counts as; larger differences are left out
    icp_photometric: bool = True
    icp_photometric_weight_m: float = 0.05
    icp_max_intensity_difference: float = 0.2
    # at the finest level ICP iterates at, intensity residuals above this are weighed down (Huber's
    # kernel); at each pyramid level the intensity structure coarser than blocks of
    # 2^icp_intensity_band_levels of its pixels (shading that moves with the camera, exposure) is
    # removed before frames are compared (shaders/icp_intensity_band.comp)
    icp_intensity_huber: float = 0.05
    icp_intensity_band_levels: int = 4
    # the photometric reference is an earlier frame's intensity, kept while the camera stays within
    # both of these of it: fewer links in the chain of references, less drift (0 = the previous
    # frame's every frame; docs/benchmarks.md, "A photometric reference that stays")
    icp_photometric_reference_max_m: float = 0.5
    icp_photometric_reference_max_deg: float = 20.0
    prediction_level: Optional[int] = None  # pyramid level of the tracking prediction; None = automatic, 0 = the paper
    tracking: str = "model"  # "model" (frame-to-model, the paper) or "frame" (frame-to-frame)
    constant_velocity: bool = True  # start ICP from the last motion applied again (False: last pose, the paper)
    health: HealthThresholds = field(default_factory=HealthThresholds)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    reacquire_threshold_scale: float = 2.0  # ICP thresholds are widened by this while re-acquiring
    relocalisation: RelocalisationConfig = field(default_factory=RelocalisationConfig)
    loop_closure: LoopClosureConfig = field(default_factory=LoopClosureConfig)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        object.__setattr__(self, "_given", {f.name: getattr(self, f.name) for f in fields(self)})
        if self.map not in MAPS:
            raise ValueError(f"FusionConfig: map must be one of {MAPS}, got {self.map!r}")
        if self.map == "dense":
            res, size, voxel = dense_geometry(self.volume_resolution, self.volume_size_m, self.voxel_size_m)
            set_("volume_resolution", res)
            set_("volume_size_m", size)
            set_("voxel_size_m", voxel)
            if self.volume_origin_m is not None:
                set_("volume_origin_m", _triple("volume_origin_m", self.volume_origin_m, float))
        else:
            given = [n for n in DENSE_ONLY if getattr(self, n) != (0.0 if n == "volume_near_m" else None)]
            if given:
                raise ValueError(f"FusionConfig: {', '.join(given)} apply to map='dense' only; the sparse map "
                                 f"has no box (give voxel_size_m, or map='dense')")
            if self.voxel_size_m is None:
                set_("voxel_size_m", DEFAULT_VOXEL_SIZE_M)
            voxel = float(self.voxel_size_m)
            if not (voxel > 0 and math.isfinite(voxel)):
                raise ValueError(f"FusionConfig: voxel_size_m must be a positive number of metres, got {voxel}")
            set_("voxel_size_m", voxel)
        set_("icp_iterations", tuple(int(i) for i in self.icp_iterations))
        self._validate()

    def _validate(self) -> None:
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise ValueError(f"FusionConfig: {what}")

        if self.map == "dense":
            need(all(r >= 2 for r in self.volume_resolution),
                 f"volume_resolution must be >= 2 per axis, got {self.volume_resolution}")
            need(math.prod(self.volume_resolution) <= 512**3,
                 f"volume_resolution {self.volume_resolution} exceeds 512^3 voxels")
        need(self.map_budget_mb is None or (self.map == "sparse" and math.isfinite(self.map_budget_mb)
                                            and self.map_budget_mb > 0),
             f"map_budget_mb must be None or a positive number of MiB, and applies to map='sparse' only, "
             f"got {self.map_budget_mb!r} for map={self.map!r}")
        need(self.truncation_m is None or self.truncation_m > 0, f"truncation_m must be positive, got {self.truncation_m}")
        need(self.voxel_size_m <= MAX_VOXEL_SIZE_M,
             f"voxel_size_m is {self.voxel_size_m:g} m, above {MAX_VOXEL_SIZE_M:g} m: such voxels cannot resolve "
             f"what a depth camera sees (the unit is metres: 5 mm is 0.005)")
        need(self.effective_truncation_m >= MIN_TRUNCATION_VOXELS * self.voxel_size_m,
             f"truncation_m {self.effective_truncation_m:g} m is under {MIN_TRUNCATION_VOXELS:g} voxels "
             f"({MIN_TRUNCATION_VOXELS * self.voxel_size_m:g} m at {self.voxel_size_m:g} m voxels): the surface "
             f"would fall between voxels and not be fused (the default is {TRUNCATION_VOXELS:g} voxels)")
        need(self.max_weight > 0, f"max_weight must be positive, got {self.max_weight}")
        need(self.weighting in ("constant", "cos_depth"), f"weighting must be 'constant' or 'cos_depth', got {self.weighting!r}")
        need(0 <= self.depth_min_m < self.depth_max_m, f"need 0 <= depth_min_m < depth_max_m, got {self.depth_min_m}, {self.depth_max_m}")
        need(isinstance(self.bilateral_radius_px, int) and 0 <= self.bilateral_radius_px <= 15,
             "bilateral_radius_px must be an integer in 0..15")
        need(self.bilateral_sigma_space_px > 0 and self.bilateral_sigma_depth_m > 0, "bilateral sigmas must be positive")
        need(isinstance(self.pyramid_levels, int) and 1 <= self.pyramid_levels <= 5,
             f"pyramid_levels must be an integer in 1..5, got {self.pyramid_levels!r}")
        need(len(self.icp_iterations) == self.pyramid_levels, f"icp_iterations needs one count per pyramid level ({self.pyramid_levels}), got {self.icp_iterations}")
        need(all(0 <= i <= MAX_ICP_ITERATIONS for i in self.icp_iterations),
             f"icp_iterations must be in 0..{MAX_ICP_ITERATIONS} per level, got {self.icp_iterations}")
        need(self.prediction_level is None or (isinstance(self.prediction_level, int)
                                               and 0 <= self.prediction_level < self.pyramid_levels),
             f"prediction_level must be None or an integer in 0..pyramid_levels - 1, got {self.prediction_level!r}")
        need(self.icp_distance_threshold_m > 0, "icp_distance_threshold_m must be positive")
        need(0 < self.icp_angle_threshold_deg < 90, "icp_angle_threshold_deg must be in (0, 90)")
        need(self.icp_min_rotation_rad > 0 and self.icp_min_translation_m > 0,
             "icp_min_rotation_rad and icp_min_translation_m must be positive")
        need(self.icp_downsample_max_spread_m > 0, "icp_downsample_max_spread_m must be positive")
        need(0 <= self.icp_degeneracy_ratio < 1 and 0 <= self.icp_weak_ratio < 1,
             "icp_degeneracy_ratio and icp_weak_ratio must be in [0, 1)")
        need(self.icp_photometric_weight_m > 0, "icp_photometric_weight_m must be positive")
        need(self.icp_photometric_reference_max_m >= 0, "icp_photometric_reference_max_m must be >= 0")
        need(self.icp_photometric_reference_max_deg >= 0, "icp_photometric_reference_max_deg must be >= 0")
        need(0 < self.icp_max_intensity_difference <= 1, "icp_max_intensity_difference must be in (0, 1]")
        need(0 < self.icp_intensity_huber <= 1, "icp_intensity_huber must be in (0, 1]")
        need(isinstance(self.icp_intensity_band_levels, int) and 1 <= self.icp_intensity_band_levels <= 8,
             f"icp_intensity_band_levels must be an integer in 1..8, got {self.icp_intensity_band_levels!r}")
        need(self.tracking in ("model", "frame"), f"tracking must be 'model' or 'frame', got {self.tracking!r}")
        need(self.reacquire_threshold_scale >= 1.0, "reacquire_threshold_scale must be >= 1")

    @property
    def effective_truncation_m(self) -> float:
        return self.truncation_m if self.truncation_m is not None else default_truncation_m(self.voxel_size_m)

    def effective_prediction_level(self, image_width_px: int) -> int:
        """Pyramid level at which the model is raycast for tracking (level l has 1/4^l of the rays;
        ICP associates finer live levels with it pixel by pixel, vkfusion.icp.ICP model_level).
        prediction_level, or when None the coarsest level <= 2 (and < pyramid_levels) that is still
        at least PREDICTION_MIN_WIDTH_PX wide: 160 x 120 for 640 x 480 depth."""
        if self.prediction_level is not None:
            return self.prediction_level
        level = 0
        while level < min(2, self.pyramid_levels - 1) and (image_width_px >> (level + 1)) >= PREDICTION_MIN_WIDTH_PX:
            level += 1
        return level

    def origin_m(self) -> tuple[float, float, float]:
        """Dense map: world position of voxel (0, 0, 0)'s corner."""
        if self.map != "dense":
            raise ValueError("FusionConfig.origin_m() is the dense box's corner; this config's map is 'sparse'")
        if self.volume_origin_m is not None:
            return self.volume_origin_m
        sx, sy, _ = self.volume_size_m
        return (-sx / 2.0, -sy / 2.0, self.volume_near_m)

    def with_(self, **changes: Any) -> "FusionConfig":
        """A copy with `changes` applied to the values originally given (validated and resolved)."""
        return FusionConfig(**{**self._given, **changes})

    def to_dict(self) -> dict:
        return asdict(self)
