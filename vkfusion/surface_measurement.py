"""Surface measurement (KinectFusion §3.2) on the GPU: bilateral filter, depth pyramid and
camera-frame vertex/normal maps per level, kept on the GPU for tracking (see `native`)."""
from __future__ import annotations

from typing import Iterable, Optional

import numpy as np

from . import _native
from .camera import Intrinsics
from .checks import check_positive
from .config import FusionConfig
from .engine import CommandStream, default_context

__all__ = ["SurfaceMeasurement"]
_DEFAULTS = FusionConfig()  # the constructor's defaults are FusionConfig's


class SurfaceMeasurement:
    """Raw depth -> filtered depth pyramid with vertex and normal maps, on the GPU.

    intrinsics: level-0 camera; levels: pyramid levels (>= 1, each halves the size with floor
    division and must stay >= 1x1); sigma_space_px, sigma_depth_m, radius_px: bilateral filter
    (the pyramid also rejects pixels more than 3 sigma_depth_m from a block's reference);
    defaults are FusionConfig's (pyramid_levels, bilateral_*); filter_level: the pyramid level the
    bilateral filter runs at (0 = the paper; at level l the window is scaled like the pixels,
    sigma_space_px / 2^l and radius ceil(radius_px / 2^l), and the levels below l are the
    unfiltered pyramid of the raw depth, level 0 the raw depth itself); device: passed to
    `vkfusion.engine.default_context`.

    `native` is the `vkfusion._native.SurfaceMeasurement`; a pipeline uploads through
    `upload_depth_m` / `upload_depth_raw`, calls `record(stream)` and reads the GPU buffers
    (`native.depth(l)`, `native.vertex_map(l)`, `native.normal_map(l)`, `native.raw_depth_m()`)
    without readback. `measure` / `measure_raw` run the stage alone and read everything back.
    """

    def __init__(self, intrinsics: Intrinsics, levels: int = _DEFAULTS.pyramid_levels,
                 sigma_space_px: float = _DEFAULTS.bilateral_sigma_space_px,
                 sigma_depth_m: float = _DEFAULTS.bilateral_sigma_depth_m,
                 radius_px: int = _DEFAULTS.bilateral_radius_px, filter_level: int = 0,
                 device: Optional[object] = None) -> None:
        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics must be an Intrinsics, got {type(intrinsics).__name__}")
        if int(levels) != levels or levels < 1 or (intrinsics.width >> (levels - 1)) == 0 \
                or (intrinsics.height >> (levels - 1)) == 0:
            raise ValueError(f"levels must be >= 1 and keep every level >= 1x1, got {levels!r}")
        if int(radius_px) != radius_px or not 0 <= radius_px <= 15:
            raise ValueError(f"radius_px must be an integer in [0, 15], got {radius_px!r}")
        if int(filter_level) != filter_level or not 0 <= filter_level < levels:
            raise ValueError(f"filter_level must be an integer in [0, levels - 1], got {filter_level!r}")
        self.intrinsics = intrinsics
        self.levels = int(levels)
        self.filter_level = int(filter_level)
        self.sigma_space_px = check_positive("sigma_space_px", sigma_space_px)
        self.sigma_depth_m = check_positive("sigma_depth_m", sigma_depth_m)
        self.radius_px = int(radius_px)
        self.context = default_context(device)
        self.native = _native.SurfaceMeasurement(
            self.context, intrinsics.width, intrinsics.height, self.levels,
            self.sigma_space_px, self.sigma_depth_m, self.radius_px, self.filter_level)
        self._stream = CommandStream(self.context)
        self.last_stage_ms: dict[str, float] = {}

    def upload_depth_m(self, depth_m: np.ndarray) -> None:
        """depth_m: (H, W) float32 metres, finite, >= 0, 0 = invalid. Replaces the raw depth."""
        self.native.upload_depth_m(self.intrinsics.check_depth("depth_m", depth_m))

    def upload_depth_raw(self, depth_raw: np.ndarray, depth_scale: float, depth_min_m: float,
                         depth_max_m: float) -> None:
        """depth_raw: (H, W) uint16 sensor units, 0 = invalid; depth_scale: raw units per metre
        (> 0); pixels outside [depth_min_m, depth_max_m] become invalid. The GPU converts it to
        metres when the stage is next recorded."""
        depth_raw = np.asarray(depth_raw)
        if depth_raw.dtype != np.uint16 or depth_raw.ndim != 2:
            raise ValueError(f"depth_raw must be a 2-D uint16 array, got {depth_raw.dtype} {depth_raw.shape}")
        self.intrinsics.check_image("depth_raw", depth_raw)
        depth_scale = check_positive("depth_scale", depth_scale)
        depth_max_m = check_positive("depth_max_m", depth_max_m)
        depth_min_m = float(depth_min_m)
        if not np.isfinite(depth_min_m) or not 0.0 <= depth_min_m <= depth_max_m:
            raise ValueError(f"depth_min_m must be finite and in [0, depth_max_m], got {depth_min_m!r}")
        self.native.upload_depth_raw(np.ascontiguousarray(depth_raw), depth_scale, depth_min_m, depth_max_m)

    def _check_level(self, level: int) -> int:
        if int(level) != level or not 0 <= level < self.levels:
            raise ValueError(f"level must be an integer in [0, {self.levels - 1}], got {level!r}")
        return int(level)

    def record(self, stream: CommandStream, map_levels: Optional[Iterable[int]] = None) -> None:
        """Records the stage (timed as "surface_measurement") into `stream` after an upload.
        map_levels: the pyramid levels whose vertex and normal maps are computed (None: all; the
        others keep their previous contents); every level's filtered depth is computed."""
        mask = 0xFFFFFFFF if map_levels is None else sum(1 << self._check_level(l) for l in set(map_levels))
        self.native.record(stream, self.intrinsics.as_array().tolist(), mask)

    def measure(self, depth_m: np.ndarray, map_levels: Optional[Iterable[int]] = None) -> list[dict[str, np.ndarray]]:
        """Runs the stage on `depth_m` ((H, W) float32 metres, finite, >= 0, 0 = invalid);
        map_levels as in `record`.

        Returns one dict per level l: "depth_m" (H_l, W_l) float32 filtered metres (0 invalid),
        "vertex_map" and "normal_map" (H_l, W_l, 3) float32 in the camera frame (metres / unit
        vectors), NaN where invalid.
        """
        self.upload_depth_m(depth_m)
        return self._run(map_levels)

    def measure_raw(self, depth_raw: np.ndarray, depth_scale: float, depth_min_m: float,
                    depth_max_m: float) -> list[dict[str, np.ndarray]]:
        """`measure` for raw uint16 depth converted on the GPU (arguments as `upload_depth_raw`)."""
        self.upload_depth_raw(depth_raw, depth_scale, depth_min_m, depth_max_m)
        return self._run()

    def raw_depth_m(self) -> np.ndarray:
        """(H, W) float32 unfiltered metres as the last run left them (after GPU conversion)."""
        return self._download(self.native.raw_depth_m(), (self.intrinsics.height, self.intrinsics.width))

    def _run(self, map_levels: Optional[Iterable[int]] = None) -> list[dict[str, np.ndarray]]:
        self._stream.begin()
        self.record(self._stream, map_levels)
        self._stream.submit()
        self._stream.wait()
        self.last_stage_ms = dict(self._stream.stage_ms)
        return [self._read_level(level) for level in range(self.levels)]

    def _read_level(self, level: int) -> dict[str, np.ndarray]:
        w, h = self.native.level_size(level)
        return {
            "depth_m": self._download(self.native.depth(level), (h, w)),
            "vertex_map": _xyz_or_nan(self._download(self.native.vertex_map(level), (h, w, 4))),
            "normal_map": _xyz_or_nan(self._download(self.native.normal_map(level), (h, w, 4))),
        }

    @staticmethod
    def _download(buffer, shape: tuple[int, ...]) -> np.ndarray:
        count = int(np.prod(shape))
        return buffer.download(4 * count).view(np.float32).reshape(shape).copy()


def _xyz_or_nan(map4: np.ndarray) -> np.ndarray:
    """(H, W, 4) with w = 1 valid -> (H, W, 3) with NaN where w != 1."""
    return np.where((map4[..., 3] == 1.0)[..., None], map4[..., :3], np.float32(np.nan)).astype(np.float32)
