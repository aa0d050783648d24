"""Intel RealSense: a live camera or a recording (.bag, or ROS 2 .db3 as pyrealsense2 2.59 writes)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from ..errors import DataError
from .base import CameraInfo, DataLoader, RawFrame, log

LIVE = "realsense"


class _EndOfStream(Exception):
    """The recording has no more frames."""


def import_pyrealsense2() -> Any:
    """The pyrealsense2 module, or ImportError saying how to install it."""
    try:
        import pyrealsense2 as rs
    except ImportError as e:
        raise ImportError(f"RealSenseLoader needs pyrealsense2 (pip install 'vkfusion[realsense]'): {e}") from e
    return rs


def _recording_file(path: Path) -> Path:
    if not path.exists():
        raise DataError(path, "no such recording file")
    if path.is_dir():
        files = sorted(path.glob("*.db3"))
        if len(files) != 1:
            raise DataError(path, f"expected one .db3 file in the ROS 2 bag folder, found {len(files)}")
        return files[0]
    return path


def _color_rgb(rs: Any, frame: Any) -> Optional[np.ndarray]:
    data = np.asanyarray(frame.get_data())
    fmt = frame.get_profile().format()
    if fmt == rs.format.rgb8:
        return data.copy()
    if fmt == rs.format.bgr8:
        return data[..., ::-1].copy()
    if fmt in (rs.format.rgba8, rs.format.bgra8):
        rgb = data[..., :3]
        return (rgb if fmt == rs.format.rgba8 else rgb[..., ::-1]).copy()
    log.info("colour format %s not supported; colour dropped", fmt)
    return None


class RealSenseLoader(DataLoader):
    """RealSense camera (path None) or recording: depth aligned to colour when both exist.

    Depth scale from the device's depth sensor (units per metre = 1 / get_depth_scale()),
    intrinsics of the colour stream when depth is aligned to it, else of the depth stream.
    Recordings play back non-real-time, so no frame is dropped. Timestamps are the device's,
    in seconds. Length is unknown (len() raises TypeError). Live options: width, height, fps.
    """

    format_name = "realsense"

    def __init__(self, path: Union[None, str, "os.PathLike[str]"] = None, *, width: int = 640, height: int = 480,
                 fps: int = 30, align_to_color: bool = True, load_color: bool = True,
                 timeout_s: float = 5.0, **options) -> None:
        super().__init__(**options)
        self._rs = rs = import_pyrealsense2()
        self.source = LIVE if path is None else str(_recording_file(Path(path)))
        self._timeout_ms = int(timeout_s * 1000)
        self._pipeline = rs.pipeline()
        self._next_index = 0
        self._pending: Optional[tuple] = None
        profile = self._start(path is None, width, height, fps, load_color)
        self._align = self._aligner(profile, align_to_color and load_color)
        self._load_color = load_color
        sensor = profile.get_device().first_depth_sensor()
        self._resolve_depth_scale(1.0 / sensor.get_depth_scale(), self.source)
        self._setup_camera(self._camera(profile), self._first_frame(self.source))

    def _start(self, live: bool, width: int, height: int, fps: int, load_color: bool) -> Any:
        rs = self._rs
        config = rs.config()
        if live:
            config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
            if load_color:
                config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        else:
            config.enable_device_from_file(self.source, repeat_playback=False)
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as e:
            raise DataError(self.source, f"cannot start RealSense {'camera' if live else 'playback'}: {e}") from None
        if not live:
            profile.get_device().as_playback().set_real_time(False)
        return profile

    def _aligner(self, profile: Any, align: bool) -> Any:
        rs = self._rs
        types = {s.stream_type() for s in profile.get_streams()}
        if rs.stream.depth not in types:
            self._pipeline.stop()
            raise DataError(self.source, "no depth stream")
        self._has_color = rs.stream.color in types
        return rs.align(rs.stream.color) if align and self._has_color else None

    def _camera(self, profile: Any) -> CameraInfo:
        rs = self._rs
        stream = rs.stream.color if self._align is not None else rs.stream.depth
        k = profile.get_stream(stream).as_video_stream_profile().get_intrinsics()
        return CameraInfo(k.fx, k.fy, k.ppx, k.ppy, k.width, k.height, f"{self.source} ({stream} intrinsics)")

    def _num_source_frames(self) -> None:
        return None

    def __iter__(self):
        try:
            yield from self._frames(self._selected(None), self._load)
        except _EndOfStream:
            return

    def _next_frameset(self) -> Any:
        ok, frames = self._pipeline.try_wait_for_frames(self._timeout_ms)
        if not ok:
            if self.source == LIVE:
                raise DataError(LIVE, f"no frames from the camera within {self._timeout_ms / 1000:g} s")
            raise _EndOfStream()
        self._next_index += 1
        return frames

    def _load(self, index: int) -> RawFrame:
        if self._pending is not None and self._pending[0] == index:
            raw, self._pending = self._pending[1], None
            return raw
        while self._next_index < index:
            self._next_frameset()
        frames = self._next_frameset()
        raw = self._convert(frames if self._align is None else self._align.process(frames))
        if self._intrinsics is None:
            self._pending = (index, raw)
        return raw

    def _convert(self, frames: Any) -> RawFrame:
        depth = frames.get_depth_frame()
        if not depth:
            raise DataError(self.source, f"frameset {frames.get_frame_number()} has no depth frame")
        depth_raw = np.array(depth.get_data(), dtype=np.uint16)  # a copy: the sensor frame is released
        color = None
        if self._load_color and self._has_color:
            color_frame = frames.get_color_frame()
            color = _color_rgb(self._rs, color_frame) if color_frame else None
        return RawFrame(frames.get_timestamp() / 1000.0, None, color, None, self.source, depth_raw=depth_raw)

    def close(self) -> None:
        if not self._closed:
            self._pipeline.stop()
        super().close()
