"""Checks of a finished run that name the likely cause of a bad result.

`vkfusion run` puts what they find in summary.json["warnings"] and prints each as one line on
stderr. Each check is a function of what the run measured; `run_warnings` calls them all.
"""
from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .frame import Frame

DEPTH_SAMPLE_STEP = 4  # depth statistics look at every 4th pixel of every 4th row
MAX_OUTSIDE_FRACTION = 0.5  # warn when more of the measured depth lies outside the depth range
MAX_LOST_FRACTION = 0.5  # warn when more of the frames were lost


def sampled_depth_m(frame: Frame, step: int = DEPTH_SAMPLE_STEP) -> np.ndarray:
    """Metres of the measured (non-zero, valid) pixels of every `step`-th row and column, (N,)
    float32; read from the 16-bit image when the frame has one (no full conversion)."""
    if frame.depth_raw is not None:
        raw = frame.depth_raw[::step, ::step]
        raw = raw[(raw > 0) & (raw <= frame.depth_raw_max)]
        return raw.astype(np.float32) / np.float32(frame.depth_scale)
    depth = frame.depth_m[::step, ::step]
    return depth[np.isfinite(depth) & (depth > 0)]


@dataclass
class DepthStats:
    """Sampled depth measurements of a run's frames and how many lay inside the depth range."""

    depth_min_m: float
    depth_max_m: float
    measured: int = 0
    in_range: int = 0
    medians_m: list[float] = field(default_factory=list)

    def add(self, frame: Frame) -> None:
        depth = sampled_depth_m(frame)
        self.measured += depth.size
        self.in_range += int(np.count_nonzero((depth >= self.depth_min_m) & (depth <= self.depth_max_m)))
        if depth.size:
            self.medians_m.append(float(np.median(depth)))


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


def map_warnings(mesh) -> list[str]:
    """Checks of the fused map: an empty mesh. Checks that depend on the kind of map belong here."""
    if len(mesh.vertices) == 0:
        return ["the mesh is empty (0 vertices): no surface was fused inside the volume"]
    return []


def run_warnings(depth: DepthStats, depth_scale: float, lost_frames: list[dict], frames: int, mesh) -> list[str]:
    """Every check's message, most basic cause first (depth, then tracking, then the map)."""
    found = [depth_range_warning(depth, depth_scale), lost_frames_warning(lost_frames, frames)]
    return [w for w in found if w is not None] + map_warnings(mesh)
