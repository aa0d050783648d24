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
from .frame import Frame, raw_depth_to_m
from .tracking.health import rotation_angle_deg


def check_positive(name: str, value: float) -> float:
    """float(value) when it is finite and > 0, else ValueError naming `name`."""
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


DEPTH_SAMPLE_STEP = 4  # depth statistics look at every 4th pixel of every 4th row
MAX_OUTSIDE_FRACTION = 0.5  # warn when more of the measured depth lies outside the depth range
MAX_LOST_FRACTION = 0.5  # warn when more of the frames were lost
MAX_OUTSIDE_BOX_FRACTION = 0.1  # warn when more of the frames' depth lies outside a dense box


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
    """(N, 3) camera-frame points of every `step`-th row and column with depth in the range; a
    frame with a 16-bit image converts only those pixels (the GPU converts the whole frame)."""
    if frame.depth_raw is not None:
        depth = raw_depth_to_m(frame.depth_raw[::step, ::step], frame.depth_scale, frame.depth_raw_max,
                               frame.depth_range_m).astype(np.float64)
    else:
        depth = frame.depth_m[::step, ::step].astype(np.float64)
    v, u = np.mgrid[0:depth.shape[0], 0:depth.shape[1]] * step
    ok = np.isfinite(depth) & (depth >= depth_min_m) & (depth <= depth_max_m) & (depth > 0)
    z = depth[ok]
    return np.stack([(u[ok] - intr.cx) * z / intr.fx, (v[ok] - intr.cy) * z / intr.fy, z], axis=1)


@dataclass
class DepthStats:
    """Sampled depth measurements of a run's frames and how many lay inside the depth range; with
    a dense map's box (box_m: world (lo, hi) metres) and the frames' poses, how many of the in-range
    samples of the tracked frames lay outside the box."""

    depth_min_m: float
    depth_max_m: float
    intrinsics: Optional[Intrinsics] = None
    box_m: Optional[tuple[np.ndarray, np.ndarray]] = None
    measured: int = 0
    in_range: int = 0
    medians_m: list[float] = field(default_factory=list)
    box_samples: int = 0
    outside_box: int = 0

    def add(self, frame: Frame, T_world_cam: Optional[np.ndarray] = None) -> None:
        """Count `frame`'s samples; T_world_cam: its (4, 4) pose when tracked (for the box test)."""
        depth = sampled_depth_m(frame)
        self.measured += depth.size
        self.in_range += int(np.count_nonzero((depth >= self.depth_min_m) & (depth <= self.depth_max_m)))
        if depth.size:
            self.medians_m.append(float(np.median(depth)))
        if self.box_m is not None and self.intrinsics is not None and T_world_cam is not None:
            points = sampled_points_m(frame, self.intrinsics, self.depth_min_m, self.depth_max_m)
            world = points @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
            lo, hi = self.box_m
            self.box_samples += len(world)
            self.outside_box += int(np.count_nonzero(np.any((world < lo) | (world > hi), axis=1)))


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


TRAJECTORY_SCALE_TOLERANCE = 1.25  # warn when the tracked camera positions spread this much more or less than
MIN_TRUE_SPREAD_M = 0.1  # ... the true ones, where those spread at least this far (RMS about their mean)


def depth_scale_warning(depth_scale: float, format_depth_scale: Optional[float], format_name: str) -> Optional[str]:
    """A --depth-scale other than the one the data's format defines."""
    if format_depth_scale is None or math.isclose(depth_scale, format_depth_scale, rel_tol=1e-6):
        return None
    return (f"--depth-scale {depth_scale:g} differs from the {format_depth_scale:g} raw units per metre that the "
            f"{format_name} format defines: every distance is scaled by {format_depth_scale / depth_scale:.3g}; drop "
            "--depth-scale unless this recording really differs from its format")


def _spread_m(points: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


def trajectory_scale_warning(poses: list[np.ndarray], truth: list[Optional[np.ndarray]]) -> Optional[str]:
    """How far the tracked camera positions spread against the ground truth's over the same
    frames (poses and truth: (4, 4) camera-to-world per tracked frame, truth None where unknown;
    the spread, RMS about the mean, is the same in any world frame): a ratio beyond
    TRAJECTORY_SCALE_TOLERANCE says the depth is scaled wrong, which an SE(3)-aligned ATE hides."""
    pairs = [(T, G) for T, G in zip(poses, truth) if G is not None]
    if len(pairs) < 3:
        return None
    true_m = _spread_m(np.array([G[:3, 3] for _, G in pairs]))
    if true_m < MIN_TRUE_SPREAD_M:
        return None
    ratio = _spread_m(np.array([T[:3, 3] for T, _ in pairs])) / true_m
    if 1 / TRAJECTORY_SCALE_TOLERANCE <= ratio <= TRAJECTORY_SCALE_TOLERANCE:
        return None
    return (f"the tracked camera positions spread {ratio:.2f} times as far as the ground truth's "
            f"({ratio * true_m:.2f} m against {true_m:.2f} m RMS over {len(pairs)} frames): the scene is scaled "
            "wrong, most likely the depth scale (--depth-scale); the ATE, aligned without scale, does not show it")


def loss_kind(reason: str) -> str:
    """The kind of a loss reason without its numbers: 'too few inliers (12 < 300)' -> 'too few inliers'."""
    return re.split(r"[\d(]", reason, maxsplit=1)[0].strip() or reason


ICP_REACH_DEG, ICP_REACH_M = 10.0, 0.15  # frame-to-frame motion beyond which projective ICP rarely converges
TOO_LITTLE_MATCHED = ("too little of the frame matched the model: the camera moved too far between frames (fast "
                      "motion, a large --stride) or the depth is wrong (--depth-scale, --intrinsics)")
LOSS_ADVICE = {  # what each kind of loss says about the data, when the ground truth does not say more
    "too few inliers": TOO_LITTLE_MATCHED,
    "inlier ratio": TOO_LITTLE_MATCHED,
    "residual": "the frame did not align with the model: moving objects, or depth that disagrees with the model "
                "(--depth-scale, --intrinsics)",
    "unconstrained geometry": "the view constrains the pose in too few directions (a bare floor or wall, a "
                              "view into the distance): ICP cannot fix the pose along the others",
    "singular solve": "nothing of the frame matched the model, or its depth is empty",
    "translation jump": "ICP moved the camera implausibly far in one frame: fast motion or too little overlap",
    "rotation jump": "ICP turned the camera implausibly far in one frame: fast motion or too little overlap",
    "ICP and features": "ICP and the colour features put the camera in different places (fast motion, motion blur, "
                        "a scene that changed): neither pose was trusted",
    "step": "ICP moved the camera far beyond its recent motion and a second ICP start did not confirm it (fast "
            "motion, too little overlap)",
}


def frame_ranges(indices: list[int], most: int = 10) -> str:
    """'3-7, 12, 40-41' for sorted frame indices, the first `most` ranges then '...'."""
    ranges, start = [], None
    for i, k in enumerate(indices):
        if start is None:
            start = k
        if i + 1 == len(indices) or indices[i + 1] != k + 1:
            ranges.append(f"{start}" if start == k else f"{start}-{k}")
            start = None
    return ", ".join(ranges[:most]) + (", ..." if len(ranges) > most else "")


def uncertain_frames_warning(uncertain: list[dict]) -> Optional[str]:
    """Frames whose first ICP result was not taken as it was (summary.json uncertain_frames: its
    doubt, its state): where they are, why, and how many were lost for it."""
    if not uncertain:
        return None
    n, lost = len(uncertain), sum(f["state"] == "lost" for f in uncertain)
    kinds = ", ".join(f"{kind} ({k})" for kind, k in Counter(loss_kind(f["doubt"]) for f in uncertain).most_common(3))
    outcome = ("lost" if lost == n else f"{lost} of them lost, the others tracked from a second ICP start" if lost
               else "tracked from a second ICP start that confirmed or replaced the first")
    where = frame_ranges(sorted(f["index"] for f in uncertain))
    return (f"tracking was uncertain at {n} frame{'s' if n > 1 else ''} ({where}): ICP's first result was doubted "
            f"({kinds}); {outcome}; each is in summary.json uncertain_frames")


FIELD_OF_VIEW_DEG = (20.0, 140.0)  # horizontal field of view of depth cameras a user would have
CENTRE_SHARE = 0.25  # the principal point lies within this share of the image size of its centre
ASPECT = 1.25  # |fx| / |fy| within this factor of square pixels


def intrinsics_warning(k: Optional[Intrinsics]) -> Optional[str]:
    """When intrinsics look implausible for a depth camera: a field of view outside
    FIELD_OF_VIEW_DEG, a principal point far from the image centre, pixels far from square, or a
    negative fx (which mirrors the image left to right; a negative fy is ICL-NUIM's convention)."""
    if k is None:
        return None
    fov = 2.0 * np.degrees(np.arctan(k.width / (2.0 * abs(k.fx))))
    problems = []
    if not FIELD_OF_VIEW_DEG[0] <= fov <= FIELD_OF_VIEW_DEG[1]:
        problems.append(f"fx {k.fx:g} gives a {fov:.0f} deg field of view over {k.width} pixels")
    if abs(k.cx - (k.width - 1) / 2) > CENTRE_SHARE * k.width or abs(k.cy - (k.height - 1) / 2) > CENTRE_SHARE * k.height:
        problems.append(f"the principal point ({k.cx:g}, {k.cy:g}) lies far from the centre of {k.width}x{k.height}")
    if not 1 / ASPECT <= abs(k.fx) / abs(k.fy) <= ASPECT:
        problems.append(f"fx {k.fx:g} and fy {k.fy:g} differ by more than {ASPECT:g}x")
    if k.fx < 0:
        problems.append(f"a negative fx ({k.fx:g}) mirrors the image left to right")
    if not problems:
        return None
    return f"the intrinsics look implausible for a depth camera: {'; '.join(problems)}; check --intrinsics or the data's file"


WEAK_SHARE = 0.2  # a run with this share of its frames degenerate is warned
ATE_VOXELS = 10.0  # an ATE this many voxels or more against the data's own ground truth is warned


def weak_tracking_warning(degenerate: int, frames: int) -> Optional[str]:
    """When the geometry left directions of the pose unconstrained on WEAK_SHARE of the frames or more."""
    if frames == 0 or degenerate < WEAK_SHARE * frames:
        return None
    return (f"tracking was weak on {degenerate} of {frames} frames ({100 * degenerate / frames:.0f} %): the "
            f"geometry left directions of the pose unconstrained (a floor and one wall, a corridor), which "
            f"followed the motion prior; the trajectory may have drifted there (summary.json degenerate_frames)")


def ate_warning(ate_m: Optional[float], voxel_size_m: Optional[float]) -> Optional[str]:
    """When the ATE against the data's own ground truth is ATE_VOXELS voxels or more."""
    if ate_m is None or voxel_size_m is None or ate_m < ATE_VOXELS * voxel_size_m:
        return None
    return (f"the ATE against the data's ground truth is {100 * ate_m:.1f} cm, {ate_m / voxel_size_m:.0f} voxels: "
            f"the trajectory and the map have drifted far; see lost_frames, degenerate_frames and uncertain_frames")


def ate_frames_warning(ate_frames: Optional[int], written_poses: int) -> Optional[str]:
    """When the ATE was measured over fewer poses than trajectory.txt holds: how many had no
    ground-truth pose within the association window."""
    if ate_frames is None or ate_frames >= written_poses:
        return None
    return (f"the ATE is over {ate_frames} of the {written_poses} written poses: the other "
            f"{written_poses - ate_frames} have no ground-truth pose stamped within 0.02 s of them")


def frame_step(T_prev: Optional[np.ndarray], T: Optional[np.ndarray]) -> Optional[tuple[float, float]]:
    """(degrees, metres) of the ground-truth motion between two camera-to-world poses, or None."""
    if T_prev is None or T is None:
        return None
    step = np.linalg.inv(T_prev) @ T
    return rotation_angle_deg(step[:3, :3]), float(np.linalg.norm(step[:3, 3]))


def lost_frames_warning(lost_frames: list[dict], frames: int, depth: Optional[DepthStats] = None) -> Optional[str]:
    """More than MAX_LOST_FRACTION of the frames lost: tracking failed. The advice follows the
    evidence: depth mostly out of range, else the ground-truth motion into the lost frames where
    known (lost_frames' "gt_step_deg", "gt_step_m"), else what the most frequent loss reason means."""
    if frames == 0 or len(lost_frames) <= MAX_LOST_FRACTION * frames:
        return None
    kind, count = Counter(loss_kind(f["reason"]) for f in lost_frames).most_common(1)[0]
    head = (f"{len(lost_frames)} of {frames} frames were lost (most often: {kind}, {count} frames; every reason is "
            "in summary.json lost_frames): the trajectory and mesh are unreliable; ")
    if depth is not None and depth.measured and depth.in_range < (1.0 - MAX_OUTSIDE_FRACTION) * depth.measured:
        return head + ("most depth lies outside the depth range: check --depth-scale and --depth-max (see the depth "
                       "warning)")
    steps = [(f["gt_step_deg"], f["gt_step_m"]) for f in lost_frames if f.get("gt_step_deg") is not None]
    if steps:
        deg, m = (float(np.median(v)) for v in zip(*steps))
        if deg > ICP_REACH_DEG or m > ICP_REACH_M:
            return head + (f"the ground truth has the camera move {deg:.0f} degrees and {m * 100:.0f} cm (median) "
                           f"into the lost frames, beyond what frame-to-frame ICP converges from (about "
                           f"{ICP_REACH_DEG:g} degrees, {ICP_REACH_M * 100:g} cm): use frames closer together "
                           "(a smaller --stride, a denser recording)")
    return head + LOSS_ADVICE.get(kind, "check the depth scale and intrinsics (--depth-scale, --intrinsics)")


def map_warnings(mesh_vertices: Optional[int], volume, depth: Optional[DepthStats] = None) -> list[str]:
    """Checks of the fused map: an empty mesh (`mesh_vertices` 0; None: no mesh was written, so
    not checked); a sparse map that ran out of room; depth of the run's frames beyond a dense map's box."""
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
    if volume.kind == "dense" and depth is not None and depth.box_m is not None and depth.box_samples:
        lo, hi = depth.box_m
        outside = depth.outside_box / depth.box_samples
        if outside > MAX_OUTSIDE_BOX_FRACTION:
            found.append(f"{outside:.0%} of the depth measured (over every tracked frame) lies outside the dense "
                         f"map's box ({lo.round(2).tolist()} .. {hi.round(2).tolist()} m) and is not fused: use the "
                         "sparse map (--map sparse, no box), or a larger --volume-size / --volume-origin")
    return found


@dataclass
class RunEvidence:
    """What a run measured for its checks: depth statistics, the data's depth scale and the one
    its format defines, the lost frames, the tracked frames' poses with their ground truth, and
    the frames whose tracking was uncertain (summary.json uncertain_frames)."""

    depth: DepthStats
    depth_scale: float
    format_depth_scale: Optional[float] = None
    format_name: str = "the data's format"
    lost_frames: list[dict] = field(default_factory=list)
    frames: int = 0
    tracked_poses: list[np.ndarray] = field(default_factory=list)
    tracked_truth: list[Optional[np.ndarray]] = field(default_factory=list)
    uncertain_frames: list[dict] = field(default_factory=list)
    ate_frames: Optional[int] = None  # poses the ATE matched to ground truth (None: no ATE)
    written_poses: int = 0  # poses in trajectory.txt
    degenerate_frames: int = 0  # frames tracked with directions the geometry left unconstrained
    ate_m: Optional[float] = None  # ATE RMSE against the data's ground truth (None: none)
    voxel_size_m: Optional[float] = None


def run_warnings(evidence: RunEvidence, mesh_vertices: Optional[int], volume) -> list[str]:
    """Every check's message, most basic cause first (depth, then tracking, then the map);
    `mesh_vertices` None when no mesh was written."""
    e = evidence
    found = [intrinsics_warning(e.depth.intrinsics), depth_scale_warning(e.depth_scale, e.format_depth_scale, e.format_name),
             depth_range_warning(e.depth, e.depth_scale), lost_frames_warning(e.lost_frames, e.frames, e.depth),
             uncertain_frames_warning(e.uncertain_frames), weak_tracking_warning(e.degenerate_frames, e.frames),
             ate_warning(e.ate_m, e.voxel_size_m), ate_frames_warning(e.ate_frames, e.written_poses),
             trajectory_scale_warning(e.tracked_poses, e.tracked_truth)]
    return [w for w in found if w is not None] + map_warnings(mesh_vertices, volume, e.depth)
