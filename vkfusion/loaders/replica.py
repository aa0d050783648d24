"""Replica renders (NICE-SLAM layout): <scene>/results/depthNNNNNN.png, frameNNNNNN.jpg, traj.txt."""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import List, Optional, Union

import numpy as np

from ..errors import DataError
from ..io.trajectory import frame_time_s, read_matrix_lines
from .base import CameraInfo, DataLoader, RawFrame, check_folder
from .images import read_color, read_depth_png
from .jsonfile import number, read_json

_DEPTH = re.compile(r"^depth(\d+)\.png$")


def scene_folder(root: Path) -> Path:
    """The folder holding results/: `root` itself, or its only subfolder that has one."""
    if (root / "results").is_dir():
        return root
    scenes = sorted(p for p in root.iterdir() if (p / "results").is_dir())
    if len(scenes) != 1:
        raise DataError(root, f"expected one scene folder with results/ inside, found {len(scenes)}")
    return scenes[0]


def read_cam_params(path: Path) -> tuple:
    """cam_params.json {"camera": {w, h, fx, fy, cx, cy, scale}} -> (CameraInfo, depth scale)."""
    data = read_json(path)
    cam = data.get("camera") if isinstance(data, dict) else None
    if not isinstance(cam, dict):
        raise DataError(path, "missing 'camera' object")
    w, h = number(path, cam, "w"), number(path, cam, "h")
    info = CameraInfo(number(path, cam, "fx"), number(path, cam, "fy"), number(path, cam, "cx"),
                      number(path, cam, "cy"), int(w), int(h), str(path))
    return info, number(path, cam, "scale")


class ReplicaLoader(DataLoader):
    """Replica render folder (the dataset root with cam_params.json, or the scene folder).

    Depth raw units per metre from cam_params.json 'scale' (6553.5), 0 invalid; colour
    frameNNNNNN.jpg registered; traj.txt line NNNNNN is the camera-to-world pose of frame NNNNNN
    (DataError when traj.txt is shorter). Timestamps are frame_time_s(NNNNNN) (NNNNNN / 30 Hz).
    """

    format_name = "replica"

    def __init__(self, path: Union[str, "os.PathLike[str]"], *, load_color: bool = True, **options) -> None:
        super().__init__(**options)
        root = check_folder(path)
        self.source = str(root)
        self.scene = scene_folder(root)
        results = self.scene / "results"
        found = sorted((int(m.group(1)), p) for p in results.iterdir() if (m := _DEPTH.match(p.name)))
        if not found:
            raise DataError(results, "no 'depthNNNNNN.png' files in folder")
        self._numbers = [n for n, _ in found]
        self._depth_files: List[Path] = [p for _, p in found]
        self.load_color = load_color
        self._poses = self._ground_truth()
        camera, scale = self._camera(root)
        self._resolve_depth_scale(scale, str(self.scene))
        self._setup_camera(camera, self._first_frame(self.scene))

    def _camera(self, root: Path) -> tuple:
        for folder in (root, self.scene, self.scene.parent):
            if (folder / "cam_params.json").is_file():
                return read_cam_params(folder / "cam_params.json")
        raise DataError(root / "cam_params.json", "missing camera parameters file")

    def _ground_truth(self) -> Optional[np.ndarray]:
        path = self.scene / "traj.txt"
        if not path.is_file():
            return None
        self.ground_truth_source = path
        _, poses = read_matrix_lines(path)
        if len(poses) <= self._numbers[-1]:
            raise DataError(path, f"{len(poses)} poses but frames are numbered up to {self._numbers[-1]}")
        return poses

    def _num_source_frames(self) -> int:
        return len(self._depth_files)

    def _load(self, index: int) -> RawFrame:
        path = self._depth_files[index]
        n = self._numbers[index]
        depth_raw = read_depth_png(path)
        color = read_color(path.with_name(f"frame{n:06d}.jpg")) if self.load_color else None
        T = None if self._poses is None else self._poses[n]
        return RawFrame(float(frame_time_s(n)), None, color, T, str(path), depth_raw=depth_raw)
