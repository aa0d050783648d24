"""Microsoft 7-Scenes sequence folders (frame-NNNNNN.depth.png / .pose.txt / .color.png|jpg)."""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import List, Optional, Union

import numpy as np

from ..errors import DataError
from ..io.trajectory import frame_time_s, numeric_lines, read_pose_file
from .base import CameraInfo, DataLoader, RawFrame, check_folder
from .images import read_color, read_depth_png

DEPTH_SCALE = 1000.0
INVALID_RAW = 65535
_DEPTH = re.compile(r"^frame-(\d+)\.depth\.png$")


def read_intrinsics_matrix(path: Path) -> CameraInfo:
    """3x3 K as three lines of three numbers (camera-intrinsics.txt) -> CameraInfo."""
    rows = list(numeric_lines(path))
    if len(rows) != 3 or any(len(r) != 3 for _, r in rows):
        raise DataError(path, f"expected a 3x3 camera matrix (3 lines of 3 numbers), got {[len(r) for _, r in rows]}")
    K = np.array([r for _, r in rows])
    if K[0, 1] != 0 or K[1, 0] != 0 or not np.allclose(K[2], [0, 0, 1]):
        raise DataError(path, f"not a pinhole camera matrix [[fx 0 cx] [0 fy cy] [0 0 1]]: {K.tolist()}")
    return CameraInfo(K[0, 0], K[1, 1], K[0, 2], K[1, 2], source=str(path))


class SevenScenesLoader(DataLoader):
    """7-Scenes sequence folder: depth in millimetres, raw 65535 and 0 invalid.

    Intrinsics from `camera-intrinsics.txt` (3x3 K) or the `intrinsics=` override (DataError when
    neither exists). Ground truth from `frame-NNNNNN.pose.txt` (camera-to-world; None when the
    file is absent). Colour is from a different, unregistered camera: None unless load_color=True.
    Timestamps are frame_time_s(frame number) (number / 30 Hz).
    """

    format_name = "7scenes"

    def __init__(self, path: Union[str, "os.PathLike[str]"], *, load_color: bool = False, **options) -> None:
        super().__init__(**options)
        self.root = check_folder(path)
        self.source = str(self.root)
        self.load_color = load_color
        found = sorted((int(m.group(1)), p) for p in self.root.iterdir() if (m := _DEPTH.match(p.name)))
        if not found:
            raise DataError(self.root, "no 'frame-NNNNNN.depth.png' files in folder")
        self._numbers: List[int] = [n for n, _ in found]
        self._depth_files: List[Path] = [p for _, p in found]
        if any(self.root.glob("*.pose.txt")):
            self.ground_truth_source = self.root
        camera = self._camera()
        self._resolve_depth_scale(DEPTH_SCALE, str(self.root))
        self._setup_camera(camera, self._first_frame(self.root))

    def _camera(self) -> Optional[CameraInfo]:
        path = self.root / "camera-intrinsics.txt"
        if path.is_file():
            return read_intrinsics_matrix(path)
        if self._intrinsics_override is None:
            raise DataError(path, "missing camera intrinsics file; pass intrinsics=(fx, fy, cx, cy) "
                                  "(7-Scenes' Kinect: 585 585 320 240)")
        return None

    def _num_source_frames(self) -> int:
        return len(self._depth_files)

    def _load(self, index: int) -> RawFrame:
        path = self._depth_files[index]
        depth_raw = read_depth_png(path)
        stem = path.name[: -len(".depth.png")]
        pose_path = path.with_name(stem + ".pose.txt")
        T = read_pose_file(pose_path) if pose_path.is_file() else None
        return RawFrame(float(frame_time_s(self._numbers[index])), None, self._color(stem), T, str(path),
                        depth_raw=depth_raw, depth_raw_max=INVALID_RAW - 1)

    def _color(self, stem: str) -> Optional[np.ndarray]:
        if not self.load_color:
            return None
        for suffix in (".color.png", ".color.jpg"):
            if (self.root / (stem + suffix)).is_file():
                return read_color(self.root / (stem + suffix))
        raise DataError(self.root / (stem + ".color.png"), "colour image missing (load_color=True)")
