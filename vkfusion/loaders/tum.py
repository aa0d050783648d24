"""TUM RGB-D benchmark folders (rgb.txt, depth.txt, optional groundtruth.txt)."""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import List, Optional, Tuple, Union

import numpy as np

from ..errors import DataError
from ..io.associate import associate
from ..io.trajectory import interpolate_poses, read_tum
from .base import CameraInfo, DataLoader, RawFrame, check_folder, log
from .images import read_color, read_depth_png

PRESETS = {
    "fr1": CameraInfo(517.3, 516.5, 318.6, 255.3, 640, 480, "TUM fr1 preset"),
    "fr2": CameraInfo(520.9, 521.0, 325.1, 249.7, 640, 480, "TUM fr2 preset"),
    "fr3": CameraInfo(535.4, 539.2, 320.1, 247.6, 640, 480, "TUM fr3 preset"),
    "default": CameraInfo(525.0, 525.0, 319.5, 239.5, 640, 480, "TUM default (registered depth)"),
}
DEPTH_SCALE = 5000.0
_FREIBURG = re.compile(r"(?<![a-z])(?:freiburg|fr)_?([123])(?![0-9])", re.IGNORECASE)


def preset_for(folder_name: str) -> CameraInfo:
    """fr1/fr2/fr3 intrinsics chosen from 'freiburgN' or 'frN' in the folder name, else TUM's default."""
    m = _FREIBURG.search(folder_name)
    return PRESETS[f"fr{m.group(1)}"] if m else PRESETS["default"]


def read_file_list(path: Path) -> Tuple[np.ndarray, List[str]]:
    """`timestamp filename` lines of rgb.txt / depth.txt -> (timestamps_s (N,), names)."""
    stamps, names = [], []
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise DataError(path, f"cannot read file list ({e})") from None
    for lineno, line in enumerate(text.splitlines(), start=1):
        tokens = line.split("#", 1)[0].split()
        if not tokens:
            continue
        if len(tokens) != 2:
            raise DataError(path, f"line {lineno}: expected 'timestamp filename', got {line.strip()!r}")
        try:
            stamps.append(float(tokens[0]))
        except ValueError:
            raise DataError(path, f"line {lineno}: non-numeric timestamp {tokens[0]!r}") from None
        names.append(tokens[1])
    order = np.argsort(stamps, kind="stable")
    return np.asarray(stamps)[order], [names[i] for i in order]


def _existing(root: Path, listing: Path) -> Tuple[np.ndarray, List[Path]]:
    """Entries of `listing` whose files exist; partial copies keep only those, none -> DataError."""
    stamps, names = read_file_list(listing)
    if not names:
        raise DataError(listing, "lists no images")
    keep = [k for k, name in enumerate(names) if (root / name).is_file()]
    if not keep:
        raise DataError(listing, f"none of the {len(names)} listed images exist under {root}")
    if len(keep) < len(names):
        log.info("%s: %d of %d listed images exist; using those (partial copy)", listing, len(keep), len(names))
    return stamps[keep], [root / names[k] for k in keep]


class TUMLoader(DataLoader):
    """TUM RGB-D folder -> frames at depth timestamps, depth 5000 raw units per metre.

    Partial copies: only listed entries whose image files exist are used (DataError if no listed
    depth image exists). With colour, depth and colour are paired by TUM's associate.py rule
    (greedy closest pairs, |dt| < max_difference s) and depth frames without a partner are
    dropped; with load_color=False, or when no colour image exists, every depth image is used.
    Ground truth is interpolated at the depth timestamp (linear translation, slerp rotation);
    frames outside the ground-truth time range get None.
    Intrinsics: fr1/fr2/fr3 presets from the folder name, else 525 525 319.5 239.5.
    """

    format_name = "tum"

    def __init__(self, path: Union[str, "os.PathLike[str]"], *, load_color: bool = True,
                 max_difference: float = 0.02, **options) -> None:
        super().__init__(**options)
        self.root = check_folder(path)
        self.source = str(self.root)
        if not (self.root / "depth.txt").is_file():
            raise DataError(self.root, "not a TUM RGB-D folder: depth.txt is missing")
        self._t_depth, self._depth_files = _existing(self.root, self.root / "depth.txt")
        self._color_files: Optional[List[Path]] = None
        if load_color and (self.root / "rgb.txt").is_file():
            self._pair_color(max_difference)
        self._poses = self._ground_truth()
        self._resolve_depth_scale(DEPTH_SCALE, str(self.root))
        preset = preset_for(self.root.resolve().name)
        self._setup_camera(preset, self._first_frame(self.root))
        if preset is PRESETS["default"] and self.intrinsics_source == preset.source:
            log.warning("%s: the folder name names no freiburg1/2/3 camera, so TUM's default intrinsics (fx fy cx cy "
                        "%g %g %g %g) are used; give --intrinsics, or keep 'freiburgN' in the folder name",
                        self.root.name, preset.fx, preset.fy, preset.cx, preset.cy)

    def _pair_color(self, max_difference: float) -> None:
        try:
            t_rgb, rgb_files = _existing(self.root, self.root / "rgb.txt")
        except DataError as e:
            log.info("no colour used: %s", e)
            return
        pairs = associate(self._t_depth, t_rgb, max_difference)
        if not pairs:
            raise DataError(self.root / "rgb.txt", f"no colour image within {max_difference} s of any depth image")
        self._t_depth = self._t_depth[[i for i, _ in pairs]]
        self._depth_files = [self._depth_files[i] for i, _ in pairs]
        self._color_files = [rgb_files[j] for _, j in pairs]

    def _ground_truth(self) -> List[Optional[np.ndarray]]:
        gt_path = self.root / "groundtruth.txt"
        if not gt_path.is_file():
            return [None] * len(self._depth_files)
        self.ground_truth_source = gt_path
        t_gt, poses = read_tum(gt_path)
        return interpolate_poses(t_gt, poses, self._t_depth)

    def _num_source_frames(self) -> int:
        return len(self._depth_files)

    def _load(self, index: int) -> RawFrame:
        path = self._depth_files[index]
        depth_raw = read_depth_png(path)
        color = read_color(self._color_files[index]) if self._color_files else None
        return RawFrame(float(self._t_depth[index]), None, color, self._poses[index], str(path), depth_raw=depth_raw)
