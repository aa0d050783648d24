"""A dense TSDF box that covers a recorded scene, sized from its ground truth: for tests and tools of the
dense map only (benchmarks must not size the measured run from ground truth; the sparse map needs no box).

The box is found in the first camera's frame (vkfusion's world): every `every`-th frame's depth
is back-projected (a pixel subsample) with its ground-truth pose relative to frame 0, the 1st to
99th percentile per axis is taken (so stray far points do not blow it up) and a margin added.
The volume has cubic voxels of `voxel_size_m`; when the box needs more than `max_voxels` voxels
(2^25 = one TSDF slab, the fast path of the raycast and marching-cubes kernels), the margin is
trimmed towards zero to fit; when even the bare box does not fit, the full margin is kept and
the volume spans several slabs (at most 512^3 voxels). `room_volume_in_first_camera` sizes the box
of a synthetic scene (vkfusion.synthetic) from its true bounds instead.

    python -m vkfusion.eval.scene_volume ../shared/data/7scenes-redkitchen [--voxel 0.01]
"""
from __future__ import annotations

import argparse
import itertools
import math
from dataclasses import dataclass
from typing import Iterable, Iterator, Optional, Sequence

import numpy as np

ONE_SLAB_VOXELS = 2 ** 25
MAX_VOXELS = 512 ** 3


@dataclass(frozen=True)
class VolumeFit:
    """A cubic-voxel volume around a box: what `fit_volume` chose and why."""

    resolution: tuple[int, int, int]
    voxel_size_m: float
    origin_m: tuple[float, float, float]  # world corner of voxel (0, 0, 0)
    box_lo_m: tuple[float, float, float]  # the covered box before the margin
    box_hi_m: tuple[float, float, float]
    margin_m: float  # margin actually used (may be trimmed below the one asked for)

    @property
    def size_m(self) -> tuple[float, float, float]:
        return tuple(r * self.voxel_size_m for r in self.resolution)

    @property
    def voxels(self) -> int:
        return math.prod(self.resolution)

    @property
    def one_slab(self) -> bool:
        return self.voxels <= ONE_SLAB_VOXELS

    def describe(self) -> str:
        r, s = self.resolution, self.size_m
        return (f"{r[0]}x{r[1]}x{r[2]} voxels of {100 * self.voxel_size_m:g} cm = {s[0]:.2f} x {s[1]:.2f} x {s[2]:.2f} m "
                f"({self.voxels / 2 ** 20:.1f} Mi voxels, {'one slab' if self.one_slab else 'several slabs'}, "
                f"margin {100 * self.margin_m:.1f} cm)")


def backproject(depth_m: np.ndarray, fx: float, fy: float, cx: float, cy: float, step: int = 4) -> np.ndarray:
    """(N, 3) camera-frame points of every `step`-th pixel (both axes) with depth > 0."""
    v, u = np.mgrid[0:depth_m.shape[0]:step, 0:depth_m.shape[1]:step]
    z = depth_m[::step, ::step].astype(np.float64)
    ok = np.isfinite(z) & (z > 0)
    z, u, v = z[ok], u[ok], v[ok]
    return np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)


def first_camera_points(frames: Iterable, intrinsics, depth_max_m: Optional[float] = 3.0,
                        step: int = 4) -> np.ndarray:
    """(N, 3) points of `frames` (vkfusion Frames with T_world_cam_gt) in the first frame's camera.

    Depth beyond `depth_max_m` (what the engines ignore) is left out. ValueError when a frame has
    no ground truth or no frame has valid depth.
    """
    k = intrinsics
    T0_inv = None
    chunks = []
    for frame in frames:
        if frame.T_world_cam_gt is None:
            raise ValueError(f"frame {frame.index} has no ground-truth pose; the scene box needs one")
        if T0_inv is None:
            T0_inv = np.linalg.inv(frame.T_world_cam_gt)
        depth = frame.depth_m
        if depth_max_m is not None:
            depth = np.where(depth <= depth_max_m, depth, 0.0)
        p = backproject(depth, k.fx, k.fy, k.cx, k.cy, step)
        T = T0_inv @ frame.T_world_cam_gt
        chunks.append(p @ T[:3, :3].T + T[:3, 3])
    if not chunks or sum(len(c) for c in chunks) == 0:
        raise ValueError("no valid depth in the sampled frames")
    return np.concatenate(chunks)


def percentile_box(points: np.ndarray, percentiles: Sequence[float] = (1.0, 99.0)) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis (lo, hi) percentiles of (N, 3) points."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"need (N, 3) points with N > 0, got shape {pts.shape}")
    return np.percentile(pts, percentiles[0], axis=0), np.percentile(pts, percentiles[1], axis=0)


def _resolution(lo: np.ndarray, hi: np.ndarray, margin_m: float, voxel_size_m: float) -> tuple[int, int, int]:
    extent = (hi - lo) + 2.0 * margin_m
    return tuple(max(2, int(math.ceil(e / voxel_size_m - 1e-9))) for e in extent)


def fit_volume(lo, hi, voxel_size_m: float = 0.01, margin_m: float = 0.1,
               max_voxels: int = ONE_SLAB_VOXELS) -> VolumeFit:
    """Cubic-voxel volume centred on box lo..hi plus `margin_m`, within `max_voxels` when possible.

    The margin is trimmed (in 1 mm steps) until the voxel count fits `max_voxels`; if the bare box
    does not fit either, the full margin is kept. ValueError above 512^3 voxels (the engine's cap).
    """
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi >= lo):
        raise ValueError(f"need 3-vectors with hi >= lo, got {lo} and {hi}")
    if not voxel_size_m > 0:
        raise ValueError(f"voxel_size_m must be positive, got {voxel_size_m}")
    if margin_m < 0:
        raise ValueError(f"margin_m must be >= 0, got {margin_m}")
    used = margin_m
    res = _resolution(lo, hi, used, voxel_size_m)
    if math.prod(res) > max_voxels:
        for mm in range(int(round(margin_m * 1000)), -1, -1):
            trial = _resolution(lo, hi, mm / 1000.0, voxel_size_m)
            if math.prod(trial) <= max_voxels:
                used, res = mm / 1000.0, trial
                break
        else:
            used, res = margin_m, _resolution(lo, hi, margin_m, voxel_size_m)
    if math.prod(res) > MAX_VOXELS:
        raise ValueError(f"the scene needs {res[0]}x{res[1]}x{res[2]} voxels of {voxel_size_m} m, over the "
                         f"512^3 limit; use a larger voxel size")
    centre = (lo + hi) / 2.0
    size = np.array(res, dtype=np.float64) * voxel_size_m
    origin = centre - size / 2.0
    return VolumeFit(res, float(voxel_size_m), tuple(float(o) for o in origin), tuple(float(x) for x in lo),
                     tuple(float(x) for x in hi), float(used))


def sampled_frames(loader, every: int = 25) -> Iterator:
    """Every `every`-th selected frame of `loader` (reading only those when the loader allows it)."""
    n = loader._num_source_frames() if hasattr(loader, "_num_source_frames") else None
    if n is not None and hasattr(loader, "_selected") and hasattr(loader, "_frames"):
        return loader._frames(loader._selected(n)[::every], loader._load)
    return itertools.islice(iter(loader), 0, None, every)


def covering_fit(loader, voxel_size_m: float = 0.01, every: int = 25, margin_m: float = 0.1,
                 percentiles: Sequence[float] = (1.0, 99.0), depth_max_m: Optional[float] = 3.0,
                 max_voxels: int = ONE_SLAB_VOXELS) -> VolumeFit:
    """The VolumeFit covering `loader`'s scene (ground truth needed) in the first camera's frame."""
    points = first_camera_points(sampled_frames(loader, every), loader.intrinsics, depth_max_m)
    lo, hi = percentile_box(points, percentiles)
    return fit_volume(lo, hi, voxel_size_m, margin_m, max_voxels)


def room_volume_in_first_camera(sequence, resolution: int = 256, margin_m: float = 0.1):
    """A dense-map FusionConfig whose cubic box covers a synthetic scene (vkfusion.synthetic), in
    the first camera's frame, sized from the scene's true bounds (no depth needed)."""
    from vkfusion.config import FusionConfig
    from vkfusion.se3 import inverse

    lo, hi = sequence.scene.bounds_m
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    in_cam0 = (inverse(sequence.T_scene_cam0) @ corners.T).T[:, :3]
    box_lo, box_hi = in_cam0.min(axis=0) - margin_m, in_cam0.max(axis=0) + margin_m
    size = float(np.max(box_hi - box_lo))
    centre = (box_lo + box_hi) / 2.0
    return FusionConfig(map="dense", volume_resolution=resolution, volume_size_m=size,
                        volume_origin_m=tuple(centre - size / 2.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence")
    ap.add_argument("--voxel", type=float, default=0.01, help="voxel edge in metres (default 0.01)")
    ap.add_argument("--every", type=int, default=25)
    ap.add_argument("--margin", type=float, default=0.1)
    ap.add_argument("--depth-max", type=float, default=3.0)
    args = ap.parse_args()
    from vkfusion import loaders

    loader = loaders.open(args.sequence)
    fit = covering_fit(loader, args.voxel, args.every, args.margin, depth_max_m=args.depth_max)
    print(f"box {np.round(fit.box_lo_m, 3)} .. {np.round(fit.box_hi_m, 3)} m (first camera)")
    print(fit.describe())
    print(f"origin {np.round(fit.origin_m, 4)}")


if __name__ == "__main__":
    main()
