"""Relocalisation: a keyframe database of random-fern codes of coarse depth images.

After Glocker et al., "Real-time RGB-D camera relocalization via randomized ferns for keyframe
encoding" (TVCG 2015), the relocaliser of InfiniTAM. A frame's depth is block-averaged to a coarse
image (`coarse_depth_m`); each of `ferns` ferns compares `fern_bits` cells of it with depth
thresholds and packs the answers into one small integer (`FernEncoder.code`). Two codes differ in
the share of ferns whose integers differ (`dissimilarity`). While tracking holds, a tracked frame
whose pose lies farther than the keyframe spacing from every keyframe becomes one (its code and
estimated pose); when tracking is lost, `KeyframeDatabase.candidates` returns the poses of the
keyframes whose codes are nearest the lost frame's, and the caller tries ICP from each.
"""
from __future__ import annotations

import numpy as np

from ..camera import Intrinsics
from ..config import RelocalisationConfig
from .health import rotation_angles_deg

__all__ = ["FernEncoder", "KeyframeDatabase", "coarse_depth_m", "dissimilarity"]


def coarse_depth_m(depth_m: np.ndarray, cell_px: int) -> np.ndarray:
    """(H // cell_px, W // cell_px) float32: the mean of each cell's valid pixels (> 0, finite),
    0 where fewer than half of a cell's pixels are valid. Rows and columns beyond the last whole
    cell are ignored. depth_m: (H, W) metres, 0 = invalid."""
    d = np.asarray(depth_m, np.float32)
    if d.ndim != 2 or cell_px < 1:
        raise ValueError(f"coarse_depth_m needs a 2-D depth image and cell_px >= 1, got {d.shape}, {cell_px}")
    rows, cols = d.shape[0] // cell_px, d.shape[1] // cell_px
    cells = d[:rows * cell_px, :cols * cell_px].reshape(rows, cell_px, cols, cell_px)
    valid = np.isfinite(cells) & (cells > 0)
    count = valid.sum(axis=(1, 3))
    total = np.where(valid, cells, 0.0).sum(axis=(1, 3), dtype=np.float64)
    mean = np.divide(total, count, out=np.zeros(count.shape), where=count > 0)
    return np.where(2 * count >= cell_px * cell_px, mean, 0.0).astype(np.float32)


def dissimilarity(codes: np.ndarray, code: np.ndarray) -> np.ndarray:
    """Share of ferns whose values differ: codes (K, F) against code (F,) -> (K,) in [0, 1]."""
    return np.mean(np.asarray(codes) != np.asarray(code)[None, :], axis=1)


class FernEncoder:
    """Random ferns over the coarse depth image of a camera: `ferns` ferns of `fern_bits` binary
    tests each; test k of fern f asks whether cell (row, col) is deeper than a threshold drawn
    uniformly in [depth_min_m, depth_max_m] (an invalid cell answers no). Seeded: the same config
    gives the same ferns."""

    def __init__(self, intrinsics: Intrinsics, config: RelocalisationConfig, depth_min_m: float,
                 depth_max_m: float) -> None:
        self.cell_px = max(1, intrinsics.width // config.code_width_cells)
        self.shape = (max(1, intrinsics.height // self.cell_px), max(1, intrinsics.width // self.cell_px))
        rng = np.random.default_rng(config.seed)
        n = (config.ferns, config.fern_bits)
        self._cells = rng.integers(0, self.shape[0] * self.shape[1], n)
        self._thresholds_m = rng.uniform(depth_min_m, depth_max_m, n).astype(np.float32)
        self._weights = (1 << np.arange(config.fern_bits)).astype(np.uint16)

    def code(self, depth_m: np.ndarray) -> tuple[np.ndarray, float]:
        """(code (ferns,) uint16, share of valid coarse cells) of a (H, W) metres depth image."""
        coarse = coarse_depth_m(depth_m, self.cell_px)[:self.shape[0], :self.shape[1]].ravel()
        bits = coarse[self._cells] > self._thresholds_m
        return (bits * self._weights).sum(axis=1).astype(np.uint16), float(np.mean(coarse > 0))


class KeyframeDatabase:
    """Keyframes (fern code, T_world_cam) kept while tracking holds; looked up when it is lost."""

    def __init__(self, intrinsics: Intrinsics, config: RelocalisationConfig, depth_min_m: float,
                 depth_max_m: float) -> None:
        self.config = config
        self.encoder = FernEncoder(intrinsics, config, depth_min_m, depth_max_m)
        self.reset()

    def reset(self) -> None:
        self._n = 0
        self._codes = np.zeros((16, self.config.ferns), np.uint16)  # rows [0, _n) hold keyframes
        self._poses = np.zeros((16, 4, 4))

    def __len__(self) -> int:
        return self._n

    @property
    def poses(self) -> np.ndarray:
        """(K, 4, 4) float64 T_world_cam of the keyframes, in the order they were added."""
        return self._poses[:self._n].copy()

    def is_novel(self, T_world_cam: np.ndarray) -> bool:
        """True when no keyframe lies within keyframe_translation_m and keyframe_rotation_deg."""
        poses = self._poses[:self._n]
        near = np.linalg.norm(poses[:, :3, 3] - T_world_cam[:3, 3], axis=1) < self.config.keyframe_translation_m
        if not np.any(near):
            return True
        R = np.einsum("kji,jl->kil", poses[near, :3, :3], T_world_cam[:3, :3])  # R_k^T R
        return not np.any(rotation_angles_deg(R) < self.config.keyframe_rotation_deg)

    def offer(self, depth_m: np.ndarray, T_world_cam: np.ndarray, novel_only: bool = True) -> bool:
        """Adds the tracked frame as a keyframe when its pose is novel (or not novel_only: a loop
        closure's frame, back where keyframes are) and enough of its coarse depth is valid (and
        there is room: at most max_keyframes). True when it was added."""
        if self._n >= self.config.max_keyframes or (novel_only and not self.is_novel(T_world_cam)):
            return False
        code, valid = self.encoder.code(depth_m)
        if valid < self.config.min_valid_fraction:
            return False
        if self._n == len(self._poses):
            self._codes = np.concatenate([self._codes, np.zeros_like(self._codes)])
            self._poses = np.concatenate([self._poses, np.zeros_like(self._poses)])
        self._codes[self._n] = code
        self._poses[self._n] = T_world_cam
        self._n += 1
        return True

    def candidates(self, depth_m: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """Up to `candidates` (T_world_cam, dissimilarity) of the keyframes nearest the frame's code,
        nearest first, each with dissimilarity <= max_dissimilarity; none when too little of the
        frame's coarse depth is valid."""
        found = self.matches(depth_m, self._n, self.config.max_dissimilarity)
        return [(self._poses[k].copy(), d) for k, d in found]

    def matches(self, depth_m: np.ndarray, before: int, max_dissimilarity: float) -> list[tuple[int, float]]:
        """(keyframe index, dissimilarity) of up to `candidates` keyframes among the first `before`
        whose codes are nearest the frame's and at most max_dissimilarity from it, nearest first."""
        d = self.dissimilarities(depth_m, before)
        if d is None:
            return []
        order = np.argsort(d, kind="stable")[:self.config.candidates]
        return [(int(k), float(d[k])) for k in order if d[k] <= max_dissimilarity]

    def dissimilarities(self, depth_m: np.ndarray, before: int):
        """(min(before, K),) float64 dissimilarity of the first `before` keyframes' codes to the
        frame's (loop closure: `before` leaves the recent keyframes out); None when there are none
        or too little of the frame's coarse depth is valid."""
        n = min(before, self._n)
        if n <= 0:
            return None
        code, valid = self.encoder.code(depth_m)
        if valid < self.config.min_valid_fraction:
            return None
        return dissimilarity(self._codes[:n], code)

    def pose(self, k: int) -> np.ndarray:
        return self._poses[k].copy()

    def set_poses(self, poses: np.ndarray) -> None:
        """Moves the keyframes to corrected poses ((K, 4, 4), K = len(self)), e.g. after a loop closed."""
        poses = np.asarray(poses, np.float64)
        if poses.shape != (self._n, 4, 4):
            raise ValueError(f"poses must be ({self._n}, 4, 4), got {poses.shape}")
        self._poses[:self._n] = poses
