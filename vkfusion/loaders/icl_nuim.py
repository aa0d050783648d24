"""ICL-NUIM folders: depth/N.png, color/N.png (N from 1), pose.txt `tx ty tz qx qy qz qw` lines."""
from __future__ import annotations

import os
from pathlib import Path
from typing import List, Optional, Union

import numpy as np

from ..errors import DataError
from ..io.trajectory import frame_time_s, read_tq
from .base import CameraInfo, DataLoader, RawFrame, check_folder
from .images import read_color, read_depth_png

DEPTH_SCALE = 5000.0
# ICL-NUIM renders with a negative fy. With fy = -480 the back-projected points
# (x, (v - cy) z / fy, z) are in the camera frame its camera-to-world poses expect;
# tests/loaders checks this against the ground truth and that +480 does not fit. (An
# equivalent choice is fy = +480 with every pose conjugated, T' = F T F, F = diag(1, -1, 1, 1),
# which also mirrors the world's y axis; we keep the data set's own poses and sign.)
CAMERA = CameraInfo(481.2, -480.0, 319.5, 239.5, 640, 480, "ICL-NUIM intrinsics")


def numbered_images(folder: Path, suffixes=(".png",)) -> List[Path]:
    """Files named <integer><suffix> in `folder`, sorted by the integer."""
    if not folder.is_dir():
        raise DataError(folder, "image folder missing")
    found = [(int(p.stem), p) for p in folder.iterdir() if p.suffix.lower() in suffixes and p.stem.isdigit()]
    if not found:
        raise DataError(folder, f"no numbered images ({'/'.join(suffixes)}) in folder")
    return [p for _, p in sorted(found)]


class ICLNUIMLoader(DataLoader):
    """ICL-NUIM living-room style folder, depth 5000 raw units per metre, registered colour.

    The k-th depth image (sorted by number) pairs with the k-th colour image and the k-th pose
    line; DataError when pose.txt has fewer poses than images. Timestamps are frame_time_s(k)
    (k / 30 Hz).
    """

    format_name = "icl-nuim"

    def __init__(self, path: Union[str, "os.PathLike[str]"], *, load_color: bool = True, **options) -> None:
        super().__init__(**options)
        self.root = check_folder(path)
        self.source = str(self.root)
        self._depth_files = numbered_images(self.root / "depth")
        self._color_files = self._colors() if load_color else None
        self._poses = self._ground_truth()
        self._resolve_depth_scale(DEPTH_SCALE, str(self.root))
        self._setup_camera(CAMERA, self._first_frame(self.root))

    def _colors(self) -> Optional[List[Path]]:
        if not (self.root / "color").is_dir():
            return None
        files = numbered_images(self.root / "color", (".png", ".jpg"))
        if [p.stem for p in files] != [p.stem for p in self._depth_files]:
            raise DataError(self.root / "color", "colour images are not numbered like the depth images")
        return files

    def _ground_truth(self) -> List[Optional[np.ndarray]]:
        path = self.root / "pose.txt"
        if not path.is_file():
            return [None] * len(self._depth_files)
        self.ground_truth_source = path
        _, poses = read_tq(path)
        if len(poses) < len(self._depth_files):
            raise DataError(path, f"{len(poses)} poses for {len(self._depth_files)} depth images")
        return list(poses)

    def _num_source_frames(self) -> int:
        return len(self._depth_files)

    def _load(self, index: int) -> RawFrame:
        path = self._depth_files[index]
        depth_raw = read_depth_png(path)
        color = read_color(self._color_files[index]) if self._color_files else None
        return RawFrame(float(frame_time_s(index)), None, color, self._poses[index], str(path),
                        depth_raw=depth_raw)
