"""DataLoader: the common interface and option handling of every RGB-D source."""
from __future__ import annotations

import logging
import math
import os
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..camera import Intrinsics
from ..errors import DataError, DataWarning
from ..frame import RAW_MAX, Frame, raw_depth_to_m
from ..io.trajectory import read_trajectory
from ..se3 import check_rigid, orthonormalize

log = logging.getLogger("vkfusion.loaders")
IntrinsicsLike = Union[Intrinsics, Sequence[float]]
MEDIAN_DEPTH_RANGE_M = (0.1, 20.0)


@dataclass
class RawFrame:
    """What a subclass reads for one source frame, before checks and depth clamping.

    depth_m: (H, W) float32 metres, 0 = invalid, or None for a 16-bit image: depth_raw (H, W)
    uint16 sensor units (0 and values above depth_raw_max invalid), scaled by the loader's
    depth_scale. color: (H, W, 3) uint8 RGB or None. T_world_cam_gt: (4, 4) float64
    camera-to-world or None. source: file named in errors.
    """

    timestamp_s: float
    depth_m: Optional[np.ndarray]
    color: Optional[np.ndarray]
    T_world_cam_gt: Optional[np.ndarray]
    source: str
    depth_raw: Optional[np.ndarray] = None
    depth_raw_max: int = RAW_MAX

    @property
    def depth_image(self) -> np.ndarray:
        """The depth array as read (raw or metres), for shape and dtype checks."""
        return self.depth_raw if self.depth_raw is not None else self.depth_m

    def metres(self, depth_scale: float) -> np.ndarray:
        """(H, W) float32 metres before the loader's depth range is applied."""
        if self.depth_raw is None:
            return self.depth_m
        return raw_depth_to_m(self.depth_raw, depth_scale, self.depth_raw_max)


@dataclass(frozen=True)
class CameraInfo:
    """Intrinsics as the data set states them; width/height None when only the images tell."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: Optional[int] = None
    height: Optional[int] = None
    source: Optional[str] = None


def _check_options(max_frames, stride, start, depth_min_m, depth_max_m, on_bad_frame) -> None:
    if max_frames is not None and (int(max_frames) != max_frames or max_frames < 1):
        raise ValueError(f"max_frames must be None or a positive integer, got {max_frames!r}")
    if int(stride) != stride or stride < 1:
        raise ValueError(f"stride must be a positive integer, got {stride!r}")
    if int(start) != start or start < 0:
        raise ValueError(f"start must be a non-negative integer, got {start!r}")
    if not np.isfinite(depth_min_m) or depth_min_m < 0:
        raise ValueError(f"depth_min_m must be finite and >= 0, got {depth_min_m!r}")
    if depth_max_m is not None and not depth_max_m > depth_min_m:
        raise ValueError(f"depth_max_m must be None or > depth_min_m={depth_min_m}, got {depth_max_m!r}")
    if on_bad_frame not in ("skip", "stop"):
        raise ValueError(f"on_bad_frame must be 'skip' or 'stop', got {on_bad_frame!r}")


class DataLoader(ABC):
    """An RGB-D sequence yielding vkfusion.Frame objects.

    Keyword-only options common to all loaders:
      max_frames: yield at most this many frames (None = all).
      stride, start: use source frames start, start + stride, ...
      depth_min_m, depth_max_m: depth outside [min, max] metres is set to 0 (invalid).
      on_bad_frame: "skip" logs a bad frame (unreadable/truncated image, wrong size or dtype,
        bad pose), records (index, message) in `self.skipped` and goes on; "stop" raises DataError.
        The first selected frame is read at construction; if it is bad, DataError is raised.
      depth_scale: raw depth units per metre, overriding the data set's value.
      intrinsics: Intrinsics or (fx, fy, cx, cy), overriding the data set's camera.
    Construction raises DataError for a missing/empty folder, malformed metadata and intrinsics
    that do not fit the images; it warns (DataWarning) when the first frame's median depth is
    outside 0.1..20 m, which usually means a wrong depth scale.

    What was read: `format_name` (as vkfusion.loaders.detect_format names it), `source` (the
    folder, file or pseudo-path), `intrinsics` with `intrinsics_source` (the file or preset they
    came from), `depth_scale`, and `ground_truth()`. `color_registered`: whether the colour
    frames carry is registered to their depth (Frame.color_registered).
    """

    format_name = ""
    color_registered = True

    def __init__(self, *, max_frames: Optional[int] = None, stride: int = 1, start: int = 0,
                 depth_min_m: float = 0.0, depth_max_m: Optional[float] = None, on_bad_frame: str = "skip",
                 depth_scale: Optional[float] = None, intrinsics: Optional[IntrinsicsLike] = None) -> None:
        _check_options(max_frames, stride, start, depth_min_m, depth_max_m, on_bad_frame)
        self.max_frames = None if max_frames is None else int(max_frames)
        self.stride = int(stride)
        self.start = int(start)
        self.depth_min_m = float(depth_min_m)
        self.depth_max_m = None if depth_max_m is None else float(depth_max_m)
        self.on_bad_frame = on_bad_frame
        self.skipped: List[Tuple[int, str]] = []
        self._depth_scale_override = depth_scale
        self._intrinsics_override = intrinsics
        self._depth_scale = float("nan")
        self._format_depth_scale: Optional[float] = None
        self._intrinsics: Optional[Intrinsics] = None
        self._closed = False
        self.ground_truth_source: Optional[Path] = None  # the data set's ground-truth file or folder
        self.source = self.format_name  # subclasses reading files replace it by their path
        self.intrinsics_source = ""

    # --- subclass hooks -------------------------------------------------------------------
    @abstractmethod
    def _num_source_frames(self) -> Optional[int]:
        """Number of frames in the source before start/stride/max_frames, None if unknown."""

    @abstractmethod
    def _load(self, index: int) -> RawFrame:
        """Read source frame `index` (0-based); raise DataError naming the file when it is bad."""

    # --- public interface -----------------------------------------------------------------
    @property
    def intrinsics(self) -> Intrinsics:
        """Depth camera intrinsics (image size included)."""
        assert self._intrinsics is not None, "subclass did not call _setup_camera"
        return self._intrinsics

    @property
    def width(self) -> int:
        """Depth image width in pixels."""
        return self.intrinsics.width

    @property
    def height(self) -> int:
        """Depth image height in pixels."""
        return self.intrinsics.height

    @property
    def depth_scale(self) -> float:
        """Raw depth units per metre (5000 for TUM, 1000 for millimetres)."""
        return self._depth_scale

    def ground_truth(self) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """The data set's ground-truth trajectory as `vkfusion eval --gt` reads it: (timestamps (N,)
        seconds, T_world_cam (N, 4, 4)) of `ground_truth_source`, or None when the data has none."""
        if self.ground_truth_source is None:
            return None
        return read_trajectory(self.ground_truth_source)

    def __len__(self) -> int:
        """Frames selected by start/stride/max_frames (bad frames skipped later are not subtracted)."""
        n = self._num_source_frames()
        if n is None:
            raise TypeError(f"{type(self).__name__} has no known length (live or streamed source)")
        return len(self._selected(n))

    def __iter__(self) -> Iterator[Frame]:
        n = self._num_source_frames()
        return self._frames(self._selected(n), self._load)

    def close(self) -> None:
        """Release files or devices; idempotent."""
        self._closed = True

    def __enter__(self) -> "DataLoader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.width}x{self.height}, depth_scale={self.depth_scale:g})"

    # --- helpers for subclasses -----------------------------------------------------------
    def _selected(self, n: Optional[int]) -> range:
        stop = n if n is not None else 2 ** 62
        indices = range(self.start, stop, self.stride)
        return indices if self.max_frames is None else indices[:self.max_frames]

    @property
    def format_depth_scale(self) -> Optional[float]:
        """The depth scale this data's format (or sensor) defines, whatever depth_scale= asked for
        (None before the loader has read it)."""
        return self._format_depth_scale

    def _resolve_depth_scale(self, default: float, source: Optional[str]) -> float:
        self._format_depth_scale = float(default)
        scale = float(default if self._depth_scale_override is None else self._depth_scale_override)
        if not np.isfinite(scale) or scale <= 0:
            raise DataError(source, f"depth scale must be a positive number of raw units per metre, got {scale!r}")
        self._depth_scale = scale
        return scale

    def _first_frame(self, where: "str | os.PathLike[str]") -> RawFrame:
        """Read the first selected frame (bad -> DataError regardless of on_bad_frame)."""
        n = self._num_source_frames()
        selected = self._selected(n)
        if len(selected) == 0:
            raise DataError(where, f"no frames selected: start={self.start} but the sequence has {n} frames")
        return self._load(selected[0])

    def _setup_camera(self, camera: Optional[CameraInfo], first: RawFrame) -> None:
        """Fix intrinsics from the override or `camera` and the first frame's size, and check them."""
        height, width = first.depth_image.shape[:2]
        override = self._intrinsics_override
        if isinstance(override, Intrinsics):
            camera = CameraInfo(override.fx, override.fy, override.cx, override.cy,
                                override.width, override.height, "intrinsics override")
        elif override is not None:
            fx, fy, cx, cy = (float(v) for v in override)
            camera = CameraInfo(fx, fy, cx, cy, source="intrinsics override")
        if camera is None:
            raise DataError(first.source, "no intrinsics known for this data; pass intrinsics=")
        self._intrinsics = _fit_intrinsics(camera, width, height, first.source)
        self.intrinsics_source = camera.source or first.source
        _warn_if_absurd(first, self._depth_scale)

    def _frames(self, indices: Iterable[int], load: Callable[[int], RawFrame]) -> Iterator[Frame]:
        for index in indices:
            if self._closed:
                raise RuntimeError(f"{type(self).__name__} is closed")
            try:
                frame = self._finish(index, load(index))
            except DataError as e:
                if self.on_bad_frame == "stop":
                    raise
                log.warning("skipping frame %d: %s", index, e)
                self.skipped.append((index, str(e)))
                continue
            yield frame

    def _finish(self, index: int, raw: RawFrame) -> Frame:
        shape = (self.height, self.width)
        depth = raw.depth_image
        if depth.ndim != 2 or depth.shape != shape:
            raise DataError(raw.source, f"depth image is {_size(depth)}, expected {self.width}x{self.height} "
                                        "like the first frame")
        expected = np.uint16 if raw.depth_raw is not None else np.float32
        if depth.dtype != expected:
            raise DataError(raw.source, f"depth has dtype {depth.dtype}, expected "
                                        f"{'uint16 sensor units' if expected == np.uint16 else 'float32 metres'}")
        color = raw.color
        if color is not None and (color.shape != (*shape, 3) or color.dtype != np.uint8):
            raise DataError(raw.source, f"colour image is {_size(color)} {color.dtype}, expected "
                                        f"{self.width}x{self.height}x3 uint8 registered to depth")
        T = raw.T_world_cam_gt
        if T is not None:
            try:
                T = check_rigid("ground-truth pose", T, tol=1e-3).copy()
            except ValueError as e:
                raise DataError(raw.source, str(e)) from None
            T[:3, :3] = orthonormalize(T[:3, :3])
        registered = self.color_registered
        if raw.depth_raw is not None:
            depth_range = (self.depth_min_m, math.inf if self.depth_max_m is None else self.depth_max_m)
            return Frame(index, float(raw.timestamp_s), None, color, T, depth_raw=depth, depth_scale=self._depth_scale,
                         depth_raw_max=raw.depth_raw_max, depth_range_m=depth_range, color_registered=registered)
        return Frame(index, float(raw.timestamp_s), self._clamp(depth), color, T, color_registered=registered)

    def _clamp(self, depth_m: np.ndarray) -> np.ndarray:
        bad = ~np.isfinite(depth_m) | (depth_m < self.depth_min_m)
        if self.depth_max_m is not None:
            bad |= depth_m > self.depth_max_m
        return np.where(bad, np.float32(0.0), depth_m).astype(np.float32, copy=False)


def check_folder(path: "str | os.PathLike[str]") -> Path:
    """`path` as a Path, or DataError when it is missing, not a folder, or empty."""
    folder = Path(path)
    if not folder.exists():
        raise DataError(folder, "no such folder")
    if not folder.is_dir():
        raise DataError(folder, "not a folder")
    if not any(folder.iterdir()):
        raise DataError(folder, "folder is empty")
    return folder


def _size(image: np.ndarray) -> str:
    return f"{image.shape[1]}x{image.shape[0]}" if image.ndim >= 2 else f"shape {image.shape}"


def _fit_intrinsics(camera: CameraInfo, width: int, height: int, image_source: str) -> Intrinsics:
    where = camera.source or image_source
    if camera.width is not None and (camera.width, camera.height) != (width, height):
        raise DataError(where, f"intrinsics are for a {camera.width}x{camera.height} image but the depth "
                               f"images are {width}x{height} ({image_source})")
    if not (-0.5 <= camera.cx <= width - 0.5 and -0.5 <= camera.cy <= height - 0.5):
        raise DataError(where, f"principal point (cx, cy) = ({camera.cx:g}, {camera.cy:g}) lies outside the "
                               f"{width}x{height} depth image")
    if min(abs(camera.fx), abs(camera.fy)) < 0.1 * max(width, height):
        raise DataError(where, f"focal lengths fx={camera.fx:g}, fy={camera.fy:g} are implausibly small for a "
                               f"{width}x{height} image (field of view over 157 degrees)")
    try:
        return Intrinsics(width, height, camera.fx, camera.fy, camera.cx, camera.cy)
    except ValueError as e:
        raise DataError(where, str(e)) from None


def _warn_if_absurd(first: RawFrame, depth_scale: float) -> None:
    depth_m = first.metres(depth_scale)
    valid = depth_m[depth_m > 0]
    if valid.size == 0:
        return
    median_m = float(np.median(valid))
    low, high = MEDIAN_DEPTH_RANGE_M
    if not low <= median_m <= high:
        warnings.warn(DataWarning(f"{first.source}: median depth of the first frame is {median_m:.3g} m with "
                                  f"depth_scale={depth_scale:g} raw units per metre; expected {low}..{high} m - "
                                  "is the depth scale right?"), stacklevel=3)
