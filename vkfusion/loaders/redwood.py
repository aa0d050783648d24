"""Redwood / Augmented ICL-NUIM folders: color/, depth/, trajectory.log, camera_primesense.json."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, List, Optional, Union

import numpy as np

from ..errors import DataError
from ..io.trajectory import frame_number, frame_time_s, read_log
from .base import CameraInfo, DataLoader, RawFrame, check_folder
from .icl_nuim import numbered_images
from .images import read_color, read_depth_png
from .jsonfile import number, read_json

DEPTH_SCALE = 1000.0
PRIMESENSE = CameraInfo(525.0, 525.0, 319.5, 239.5, 640, 480, "Redwood PrimeSense default")


def read_open3d_camera(path: Path) -> CameraInfo:
    """Open3D PinholeCameraIntrinsic JSON (width, height, column-major 3x3 intrinsic_matrix)."""
    data = read_json(path)
    width, height = number(path, data, "width"), number(path, data, "height")
    K = data.get("intrinsic_matrix") if isinstance(data, dict) else None
    if not isinstance(K, list) or len(K) != 9 or not all(isinstance(v, (int, float)) for v in K):
        raise DataError(path, "'intrinsic_matrix' must be a list of 9 numbers (column-major 3x3)")
    K = np.reshape(np.asarray(K, dtype=np.float64), (3, 3)).T
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        raise DataError(path, f"width/height must be positive integers, got {width!r}, {height!r}")
    return CameraInfo(K[0, 0], K[1, 1], K[0, 2], K[1, 2], int(width), int(height), str(path))


class RedwoodLoader(DataLoader):
    """Redwood RGB-D folder: depth/NNNNN.png in millimetres, color/NNNNN.jpg registered.

    Intrinsics from camera_primesense.json (Open3D format) when present, else PrimeSense
    525 525 319.5 239.5. Ground truth from trajectory.log: the pose whose header `i i i+1` has
    i equal to the depth image number, None when absent. Timestamps are frame_time_s(number)
    (number / 30 Hz).
    """

    format_name = "redwood"

    def __init__(self, path: Union[str, "os.PathLike[str]"], *, load_color: bool = True, **options) -> None:
        super().__init__(**options)
        self.root = check_folder(path)
        self.source = str(self.root)
        self._depth_files = numbered_images(self.root / "depth")
        self._color_files = self._colors() if load_color else None
        self._poses = self._ground_truth()
        json_path = self.root / "camera_primesense.json"
        camera = read_open3d_camera(json_path) if json_path.is_file() else PRIMESENSE
        self._resolve_depth_scale(DEPTH_SCALE, str(self.root))
        self._setup_camera(camera, self._first_frame(self.root))

    def _colors(self) -> Optional[List[Path]]:
        folder = self.root / "color"
        if not folder.is_dir():
            return None
        by_number = {int(p.stem): p for p in numbered_images(folder, (".jpg", ".png"))}
        missing = [p.name for p in self._depth_files if int(p.stem) not in by_number]
        if missing:
            raise DataError(folder, f"no colour image for depth {missing[0]} ({len(missing)} missing)")
        return [by_number[int(p.stem)] for p in self._depth_files]

    def _ground_truth(self) -> Dict[int, np.ndarray]:
        path = self.root / "trajectory.log"
        if not path.is_file():
            return {}
        self.ground_truth_source = path
        stamps, poses = read_log(path)
        return {int(i): T for i, T in zip(frame_number(stamps), poses)}

    def _num_source_frames(self) -> int:
        return len(self._depth_files)

    def _load(self, index: int) -> RawFrame:
        path = self._depth_files[index]
        number_ = int(path.stem)
        depth_raw = read_depth_png(path)
        color = read_color(self._color_files[index]) if self._color_files else None
        return RawFrame(float(frame_time_s(number_)), None, color, self._poses.get(number_), str(path),
                        depth_raw=depth_raw)
