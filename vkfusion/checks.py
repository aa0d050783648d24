"""Checks that name what is wrong: of an argument (for the stage wrappers), and of a finished run.

Arguments: `check_positive` raises ValueError naming the argument.

Runs: `vkfusion run` puts what the run checks find in summary.json["warnings"] and prints each as
one line on stderr. Each check is a function of what the run measured; `run_warnings` calls them all.
"""
from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .camera import Intrinsics
from .frame import Frame


def check_positive(name: str, value: float) -> float:
    """float(value) when it is finite and > 0, else ValueError naming `name`."""
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


DEPTH_SAMPLE_STEP = 4  # depth statistics look at every 4th pixel of every 4th row
MAX_OUTSIDE_FRACTION = 0.5  # warn when more of the measured depth lies outside the depth range
MAX_LOST_FRACTION = 0.5  # warn when more of the frames were lost
MAX_OUTSIDE_BOX_FRACTION = 0.1  # warn when more of the first frame's depth lies outside a dense box


def sampled_depth_m(frame: Frame, step: int = DEPTH_SAMPLE_STEP) -> np.ndarray:
    """Metres of the measured (non-zero, valid) pixels of every `step`-th row and column, (N,)
    float32; read from the 16-bit image when the frame has one (no full conversion)."""
    if frame.depth_raw is not None:
        raw = frame.depth_raw[::step, ::step]
        raw = raw[(raw > 0) & (raw <= frame.depth_raw_max)]
        return raw.astype(np.float32) / np.float32(frame.depth_scale)
    depth = frame.depth_m[::step, ::step]
    return depth[np.isfinite(depth) & (depth > 0)]


def sampled_points_m(frame: Frame, intr: Intrinsics, depth_min_m: float, depth_max_m: float,
                     step: int = DEPTH_SAMPLE_STEP) -> np.ndarray:
    """(N, 3) camera-frame points of every `step`-th row and column with depth in the range."""
    depth = frame.depth_m[::step, ::step].astype(np.float64)
    v, u = np.mgrid[0:depth.shape[0], 0:depth.shape[1]] * step
    ok = np.isfinite(depth) & (depth >= depth_min_m) & (depth <= depth_max_m) & (depth > 0)
    z = depth[ok]
    return np.stack([(u[ok] - intr.cx) * z / intr.fx, (v[ok] - intr.cy) * z / intr.fy, z], axis=1)


@dataclass
class DepthStats:
    """Sampled depth measurements of a run's frames and how many lay inside the depth range; the
    first frame's in-range samples as camera-frame points (the world is the first camera)."""

    depth_min_m: float
    depth_max_m: float
    intrinsics: Optional[Intrinsics] = None
    measured: int = 0
    in_range: int = 0
    medians_m: list[float] = field(default_factory=list)
    first_points_m: Optional[np.ndarray] = None

    def add(self, frame: Frame) -> None:
        depth = sampled_depth_m(frame)
        self.measured += depth.size
        self.in_range += int(np.count_nonzero((depth >= self.depth_min_m) & (depth <= self.depth_max_m)))
        if depth.size:
            self.medians_m.append(float(np.median(depth)))
        if self.first_points_m is None and self.intrinsics is not None:
            self.first_points_m = sampled_points_m(frame, self.intrinsics, self.depth_min_m, self.depth_max_m)


def depth_range_warning(depth: DepthStats, depth_scale: float) -> Optional[str]:
    """Most measured depth outside [depth_min_m, depth_max_m]: a wrong depth scale or depth limit."""
    if depth.measured == 0:
        return "no frame had any depth measurement (every depth pixel is 0 or invalid)"
    outside = 1.0 - depth.in_range / depth.measured
    if outside <= MAX_OUTSIDE_FRACTION:
        return None
    return (f"{outside:.0%} of the depth measurements lie outside the depth range {depth.depth_min_m:g}.."
            f"{depth.depth_max_m:g} m (median depth {np.median(depth.medians_m):.3g} m at a depth scale of "
            f"{depth_scale:g} raw units per metre): check --depth-scale, or raise --depth-max")


def loss_kind(reason: str) -> str:
    """The kind of a loss reason without its numbers: 'too few inliers (12 < 300)' -> 'too few inliers'."""
    return re.split(r"[\d(]", reason, maxsplit=1)[0].strip() or reason


def lost_frames_warning(lost_frames: list[dict], frames: int) -> Optional[str]:
    """More than MAX_LOST_FRACTION of the frames lost: tracking failed."""
    if frames == 0 or len(lost_frames) <= MAX_LOST_FRACTION * frames:
        return None
    kind, count = Counter(loss_kind(f["reason"]) for f in lost_frames).most_common(1)[0]
    return (f"{len(lost_frames)} of {frames} frames were lost (most often: {kind}, {count} frames; every reason is "
            "in summary.json lost_frames): the trajectory and mesh are unreliable; check the depth scale and "
            "intrinsics (--depth-scale, --intrinsics)")


def map_warnings(mesh_vertices: Optional[int], volume, depth: Optional[DepthStats] = None) -> list[str]:
    """Checks of the fused map: an empty mesh (`mesh_vertices` 0; None: no mesh was written, so
    not checked); a sparse map that ran out of room; depth of the first frame beyond a dense map's box."""
    found = []
    if mesh_vertices == 0:
        found.append("the mesh is empty (0 vertices): no surface was fused")
    summary = volume.summary()
    if summary.get("map_full"):
        budget = summary.get("map_budget_bytes")
        within = f", budget {budget / 2**20:.0f} MiB" if budget else ""
        found.append(f"the map ran out of room (device memory or block capacity {summary['block_capacity']}{within}): "
                     f"{summary['dropped_blocks']} block requests were refused and those parts of the scene "
                     "were not fused: one view needed more blocks than the device holds; use a larger "
                     "--map-budget, a larger --voxel-size or a smaller --depth-max")
    budget, capacity = summary.get("map_budget_bytes"), summary.get("map_capacity_bytes")
    pages_bound = summary.get("block_capacity") == 4 * summary.get("page_blocks", 0)
    if budget and capacity and pages_bound and capacity < 0.99 * budget and summary.get("swap_outs"):
        found.append(f"the map streamed at {capacity / 2**20:.0f} MiB, below its {budget / 2**20:.0f} MiB budget: "
                     f"this device's buffers hold 4 pool pages of {summary['page_blocks']} blocks "
                     f"({summary['block_capacity']} blocks; maxStorageBufferRange)")
    if summary.get("budget_overflow_views"):
        found.append(f"{summary['budget_overflow_views']} views reached more stored blocks than the device budget "
                     "holds: those frames fetched from host memory only the blocks their integration asked for "
                     "(merged, equal up to rounding), so their tracking raycast and renders missed stored blocks "
                     "just beyond the measured surface (a larger --map-budget avoids it)")
    if summary.get("host_memory_full"):
        found.append("host memory ran out for the blocks leaving the device; they stayed there and later blocks "
                     "were refused (see dropped_blocks)")
    if summary.get("swap_conflicts"):
        found.append(f"{summary['swap_conflicts']} blocks were fused afresh while their stored copy waited in host "
                     "memory (merged by weighted average when they left the device)")
    if volume.kind == "dense" and depth is not None and depth.first_points_m is not None and len(depth.first_points_m):
        lo, hi = volume.bounds_m()
        outside = float(np.mean(np.any((depth.first_points_m < lo) | (depth.first_points_m > hi), axis=1)))
        if outside > MAX_OUTSIDE_BOX_FRACTION:
            found.append(f"{outside:.0%} of the first frame's depth lies outside the dense map's box "
                         f"({lo.round(2).tolist()} .. {hi.round(2).tolist()} m) and is not fused: use the sparse "
                         "map (--map sparse, no box), or a larger --volume-size / --volume-origin")
    return found


def run_warnings(depth: DepthStats, depth_scale: float, lost_frames: list[dict], frames: int,
                 mesh_vertices: Optional[int], volume) -> list[str]:
    """Every check's message, most basic cause first (depth, then tracking, then the map);
    `mesh_vertices` None when no mesh was written."""
    found = [depth_range_warning(depth, depth_scale), lost_frames_warning(lost_frames, frames)]
    return [w for w in found if w is not None] + map_warnings(mesh_vertices, volume, depth)
