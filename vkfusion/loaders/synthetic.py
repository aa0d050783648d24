"""SyntheticLoader: frames from vkfusion.synthetic.SyntheticSequence (rendered test scenes)."""
from __future__ import annotations

from typing import Any, Optional

import numpy as np

from ..errors import DataError
from .base import CameraInfo, DataLoader, RawFrame

SOURCE = "synthetic"


class SyntheticLoader(DataLoader):
    """Wraps SyntheticSequence(n_frames=, width=, height=, seed=, **options).

    Depth is already metres (depth_scale reported as 1.0; a depth_scale override is an error),
    colour is registered, ground truth exact. Loader options (max_frames, stride, start, depth
    clamp, on_bad_frame, intrinsics) are keyword-only; everything else goes to the sequence.
    """

    format_name = SOURCE

    def __init__(self, *, n_frames: int = 60, width: int = 640, height: int = 480, seed: int = 0,
                 max_frames: Optional[int] = None, stride: int = 1, start: int = 0, depth_min_m: float = 0.0,
                 depth_max_m: Optional[float] = None, on_bad_frame: str = "skip", depth_scale: Optional[float] = None,
                 intrinsics=None, **sequence_options: Any) -> None:
        super().__init__(max_frames=max_frames, stride=stride, start=start, depth_min_m=depth_min_m,
                         depth_max_m=depth_max_m, on_bad_frame=on_bad_frame, intrinsics=intrinsics)
        if depth_scale is not None:
            raise DataError(SOURCE, "synthetic depth is in metres already; depth_scale cannot be overridden")
        from ..synthetic import SyntheticSequence

        self.sequence = SyntheticSequence(n_frames=n_frames, width=width, height=height, seed=seed,
                                          **sequence_options)
        self._resolve_depth_scale(1.0, SOURCE)
        k = self.sequence.intrinsics
        camera = CameraInfo(k.fx, k.fy, k.cx, k.cy, k.width, k.height, SOURCE)
        self._setup_camera(camera, self._first_frame(SOURCE))

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """(timestamps (N,) s, T_world_cam (N, 4, 4) in scene coordinates) of every frame."""
        seq = self.sequence
        return np.arange(len(seq)) / seq.fps, seq.poses

    def _num_source_frames(self) -> int:
        return len(self.sequence)

    def _load(self, index: int) -> RawFrame:
        depth_m, color, T_world_cam, timestamp_s = self.sequence.frame(index)
        depth_m = np.asarray(depth_m)
        if depth_m.dtype != np.float32:
            raise DataError(f"{SOURCE}[{index}]", f"depth has dtype {depth_m.dtype}, expected float32 metres")
        return RawFrame(timestamp_s, depth_m, color, T_world_cam, f"{SOURCE}[{index}]")
