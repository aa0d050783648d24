"""Folders of frame-NNNNNN.depth.png / .color.png|jpg / .pose.txt (7-Scenes, SUN3D, 3DMatch layout)."""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import List, Optional, Union

import numpy as np

from ..errors import DataError
from ..frame import RAW_MAX
from ..io.trajectory import frame_time_s, numeric_lines, read_pose_file
from .base import CameraInfo, DataLoader, RawFrame, check_folder
from .images import read_color, read_depth_png

DEPTH_SCALE = 1000.0
INTRINSICS_FILE = "camera-intrinsics.txt"
COLOR_SUFFIXES = (".color.png", ".color.jpg")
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


def has_frame_files(folder: Path) -> bool:
    """True when `folder` holds frame-NNNNNN.depth.png files."""
    return any(_DEPTH.match(p.name) for p in folder.iterdir())


class FrameFolderLoader(DataLoader):
    """A folder of frame-NNNNNN.depth.png (millimetres, 0 invalid, and raw values above
    `depth_raw_max`), frame-NNNNNN.color.png|jpg and frame-NNNNNN.pose.txt (4x4 camera-to-world).

    Intrinsics from camera-intrinsics.txt (3x3 K) in the folder or its parent, or the
    `intrinsics=` override (DataError when neither exists). Ground truth None where a pose file is
    absent. Colour with load_color (default `color_registered`): DataError for a frame without
    its colour image. Timestamps are frame_time_s(NNNNNN) (NNNNNN / 30 Hz). Subclasses set the
    data set's `format_name`, `color_registered`, `depth_raw_max` and `camera_hint`.
    """

    color_registered = False
    depth_raw_max = RAW_MAX
    camera_hint = ""  # appended to the missing-intrinsics message

    def __init__(self, path: Union[str, "os.PathLike[str]"], *, load_color: Optional[bool] = None,
                 **options) -> None:
        super().__init__(**options)
        self.root = check_folder(path)
        self.source = str(self.root)
        self.load_color = self.color_registered if load_color is None else bool(load_color)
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
        for folder in (self.root, self.root.parent):
            if (folder / INTRINSICS_FILE).is_file():
                return read_intrinsics_matrix(folder / INTRINSICS_FILE)
        if self._intrinsics_override is None:
            raise DataError(self.root / INTRINSICS_FILE,
                            f"missing camera intrinsics: no {INTRINSICS_FILE} in this folder or its parent; give "
                            f"the camera with --intrinsics fx,fy,cx,cy (Python: intrinsics=(fx, fy, cx, cy))"
                            f"{self.camera_hint}")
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
                        depth_raw=depth_raw, depth_raw_max=self.depth_raw_max)

    def _color(self, stem: str) -> Optional[np.ndarray]:
        if not self.load_color:
            return None
        for suffix in COLOR_SUFFIXES:
            if (self.root / (stem + suffix)).is_file():
                return read_color(self.root / (stem + suffix))
        raise DataError(self.root / (stem + COLOR_SUFFIXES[0]), "colour image missing (load_color=True)")
