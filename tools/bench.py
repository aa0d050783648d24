"""vkfusion vs Open3D dense SLAM on the same frames at the same voxel size, truncation, depth range,
mesh weight threshold and colour work: speed, per-stage GPU time, memory (in use and capacity
apart), accuracy, and mesh quality where the scene's true surface is known.

    OPENBLAS_NUM_THREADS=1 python tools/bench.py SEQUENCE [--frames N] [--rounds R] [--voxel M]
        [--truncation-voxels T] [--depth-max M] [--weight-threshold W] [--depth-only]
        [--map sparse|dense] [--out DIR]

SEQUENCE is a data folder (any format vkfusion.loaders.open reads, e.g. a 7-Scenes sequence) or
`synthetic` (vkfusion's synthetic room, N frames at 640x480, default 300), which is rendered once
to a temporary 7-Scenes-layout folder of 16-bit millimetre depth PNGs and RGB colour PNGs so that
both engines decode files. Each of the R rounds (default 3) runs each engine once, in its own
subprocess (so the peak RSS, VmHWM of the child, is that engine's alone), alternating which goes
first. Both time by wall clock from before the engine is created to after the mesh is extracted
(start-up, every frame with its depth and colour decoding, and mesh extraction; writing the mesh
file is not timed): that is the headline fps. The frame loop alone (fusion-only fps), the start-up
and the mesh extraction are reported beside it.

Like with like: both engines fuse with voxel edge --voxel (default Open3D's 3/512 m), truncation
--truncation-voxels voxels (default vkfusion's default truncation at that voxel size, 4 voxels
and at least 2.5 cm, expressed in voxels) and depths up to --depth-max (default FusionConfig's),
and extract the mesh at the same weight threshold --weight-threshold W (default 3, the
surface_weight_thr of Open3D's dense_slam example and the default of its extract_triangle_mesh):
a marching-cubes cell with a corner observed W times or fewer is skipped by both (vkfusion_min_weight
gives vkfusion's min_weight for that). Colour: Open3D's slam model always holds a colour channel and
its integrate always reads a colour image, so by default both integrate the data's colour images
(7-Scenes colour is not registered to depth: the same work all the same), decoded inside both timed
loops; --depth-only runs both without colour (vkfusion FusionConfig(color=False), Open3D a 0x0
colour image, which its integrate skips). Memory, for both: the map's blocks in use and the pool
capacity it holds, each times the bytes of one block's voxels (vkfusion also the bytes of every map
buffer, map_memory_bytes), and the process's peak RSS; Open3D's pool of 40000 blocks is allocated
zero-filled at start-up, so it is resident and in its RSS whether used or not. Every value of both
configurations is printed in the table. Nothing from ground truth shapes either run: vkfusion runs
FusionConfig defaults otherwise (the sparse map; --map dense for the dense box placed by the
defaults), Open3D its dense_slam example (tools/bench_open3d.py). Ground truth only scores: ATE
(vkfusion.eval.metrics.ate, SE(3)-aligned, index-matched frames) and, for the synthetic room, mesh
accuracy (median distance of the mesh's vertices to the true surface) and completeness (share of
the points sampled on the true surface every 1 cm that the frames observed, i.e. that some 10th
frame measured within 2 cm, which lie within 2 cm of the mesh), each mesh placed by the SE(3) that
aligns its engine's trajectory to the ground truth (its camera positions, as ATE does, and the
points 1 m ahead of each camera, which fix the rotation on a short or straight path), so that an
early tracking offset is not counted a second time as a mesh error. Nothing cut off: the share of
the first and the last frame's depth points, placed with the engine's own poses, within 2 voxels of
its mesh (where drift between visits moves a surface, or the sensor's noise at range exceeds 2
voxels, this falls below 100 % with nothing cut off). Each engine's last-round trajectory is
written to DIR/trajectory_<engine>.txt (TUM format, frame / 30 Hz) beside DIR/mesh_<engine>.ply.
Prints a markdown table and writes DIR/bench.md and DIR/bench.json (every number, per round,
and the machine: CPU model, cores, Vulkan device, Open3D version, vkfusion commit).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from bench_open3d import DEFAULTS as O3D, block_bytes, block_memory, peak_rss_mib
from vkfusion.io.trajectory import frame_time_s, write_tum
from vkfusion.run import stage_means

TOOLS = Path(__file__).resolve().parent
OPEN3D_VOXEL_M = 3.0 / 512  # Open3D's dense_slam default voxel (its default_config.yml writes 0.0058)
SYNTHETIC_DEFAULT_FRAMES = 300
COMPLETENESS_M = 0.02  # a true-surface point counts as reconstructed within this distance of the mesh
REACH_VOXELS = 2  # a measured depth point counts as in the map within this many voxels of the mesh
ENGINES = ("vkfusion", "open3d")
WEIGHT_THRESHOLD = O3D["surface_weight_thr"]  # Open3D dense_slam's mesh weight threshold (3.0)
VKFUSION_BLOCK_VOXELS = 8**3  # vkfusion.maps.sparse_tsdf_volume.BLOCK_VOXELS
VKFUSION_VOXEL_BYTES = 4  # packed TSDF + unorm16 weight (shaders/include/tsdf_voxel.glsl); colour RGBA8 another 4
MIB = 2**20


# --- pure helpers (tested in tests/unit/test_bench_tools.py) ------------------------------------
def cpu_model(cpuinfo_text: str) -> str:
    """The 'model name' of /proc/cpuinfo text (first one), else 'unknown'."""
    for line in cpuinfo_text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() in ("model name", "Model", "Hardware") and value.strip():
            return value.strip()
    return "unknown"


def spread(values: Sequence[float]) -> dict:
    """median, min, max and the values themselves."""
    v = [float(x) for x in values]
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "values": v}


def vkfusion_min_weight(weight_threshold: float, max_weight: float) -> float:
    """vkfusion's marching-cubes min_weight that skips exactly the cells Open3D's
    extract_triangle_mesh(weight_threshold) skips: those with a corner of weight <= weight_threshold.

    Both engines add 1 per observation (vkfusion's constant weighting), so weights are whole
    counts; vkfusion stores weight k as the unorm16 round(k / max_weight * 65535) (= 512 k at
    max_weight 128) and keeps a corner when that exceeds floor(min_weight / max_weight * 65535), so
    min_weight = k itself would keep weight k (512 k > floor(511.99 k)). Halfway to the next count,
    floor(weight_threshold) + 0.5, keeps exactly the counts above weight_threshold, as Open3D does.
    ValueError unless 0 <= weight_threshold and the result is below max_weight."""
    if not (math.isfinite(weight_threshold) and weight_threshold >= 0):
        raise ValueError(f"weight threshold must be finite and >= 0, got {weight_threshold}")
    w = math.floor(weight_threshold) + 0.5
    if w >= max_weight:
        raise ValueError(f"weight threshold {weight_threshold} reaches vkfusion's max_weight {max_weight}")
    return w


def vkfusion_memory(summary: dict, pool_blocks: Optional[int], color: bool) -> dict:
    """block_memory of vkfusion's map from its summary() (allocated_blocks, map_memory_bytes) and
    the pool's block capacity now (BlockMap.capacity; it grows on demand); a block is 8^3 voxels of
    4 bytes (packed TSDF and weight) plus 4 (RGBA8) with colour. A dense map is its whole box."""
    if summary.get("map") != "sparse":
        return block_memory(None, None, None, summary["map_memory_bytes"])
    bpb = block_bytes(VKFUSION_BLOCK_VOXELS, [VKFUSION_VOXEL_BYTES] * (2 if color else 1))
    return block_memory(summary["allocated_blocks"], pool_blocks, bpb, summary["map_memory_bytes"],
                        VKFUSION_BLOCK_VOXELS)


def rss_less_unused_pool_mib(peak_rss_mib: float, memory: dict) -> float:
    """Peak RSS less the pool capacity no block used (capacity_bytes - used_bytes), in MiB: an
    estimate of the peak with a pool sized to what was used. Both engines fill their whole pool when
    it is created or grown (Open3D zero-fills its 40000 blocks at start-up; vkfusion fills each page
    with vkCmdFillBuffer, host memory on lavapipe), so all of it is resident."""
    return peak_rss_mib - (memory["capacity_bytes"] - memory["used_bytes"]) / MIB


ROUND_FIGURES = ("fps", "fusion_fps", "startup_s", "fusion_s", "mesh_s", "peak_rss_mib", "rss_less_unused_mib",
                 "map_used_mib", "map_capacity_mib", "map_held_mib", "blocks_used", "blocks_capacity",
                 "mesh_vertices", "ate_rmse_m", "mesh_accuracy_m", "mesh_completeness", "reach_first", "reach_last")


def round_figures(result: dict) -> dict:
    """A child's result with the derived per-round figures: map memory in MiB (used, capacity,
    held), blocks, and peak RSS less the unused pool (absent where the result has no memory)."""
    out = dict(result)
    memory = result.get("memory")
    if memory:
        out.update({"map_used_mib": memory["used_bytes"] / MIB, "map_capacity_mib": memory["capacity_bytes"] / MIB,
                    "map_held_mib": memory["held_bytes"] / MIB, "blocks_used": memory["blocks_used"],
                    "blocks_capacity": memory["blocks_capacity"]})
        if "peak_rss_mib" in result:
            out["rss_less_unused_mib"] = rss_less_unused_pool_mib(result["peak_rss_mib"], memory)
    return out


def summarize(rounds: Sequence[dict]) -> dict:
    """rounds: [{"vkfusion": result, "open3d": result}, ...] with fps, peak_rss_mib, ate_rmse_m,
    tracked, frames (and stage_ms for vkfusion; optionally fusion_fps, startup_s, mesh_s, memory, ...)
    -> medians and spreads per engine (None where a figure is missing in some round), the fps ratio
    (whole run) and the frame-loop fps ratio (None without fusion_fps)."""
    out: dict = {}
    for engine in ENGINES:
        rs = [round_figures(r[engine]) for r in rounds]
        e = {"frames": rs[0]["frames"], "tracked": spread([r["tracked"] for r in rs])}
        for key in ROUND_FIGURES:
            values = [r.get(key) for r in rs]
            e[key] = spread(values) if all(v is not None for v in values) else None
        if engine == "vkfusion":
            stages = sorted({k for r in rs for k in r["stage_ms"]})
            e["stage_ms"] = {k: statistics.median([r["stage_ms"][k] for r in rs if k in r["stage_ms"]])
                             for k in stages}
        out[engine] = e
    out["fps_ratio"] = spread([r["vkfusion"]["fps"] / r["open3d"]["fps"] for r in rounds])
    loop = [(r["vkfusion"].get("fusion_fps"), r["open3d"].get("fusion_fps")) for r in rounds]
    out["fusion_fps_ratio"] = spread([a / b for a, b in loop]) if all(a and b for a, b in loop) else None
    return out


def _med(s: Optional[dict], fmt: str, scale: float = 1.0) -> str:
    if s is None:
        return "n/a"
    med, lo, hi = (scale * s[k] for k in ("median", "min", "max"))
    if len(s["values"]) == 1 or lo == hi:
        return format(med, fmt)
    return f"{format(med, fmt)} ({format(lo, fmt)}–{format(hi, fmt)})"


def _pair(engine: dict, a: str, b: str, fmt: str, scale: float = 1.0) -> str:
    return f"{_med(engine.get(a), fmt, scale)} / {_med(engine.get(b), fmt, scale)}"


def _ratio(r: Optional[dict]) -> str:
    if r is None:
        return "n/a"
    return f"**{r['median']:.2f}**" + ("" if len(r["values"]) == 1 else f" (min–max {r['min']:.2f}–{r['max']:.2f})")


def _blocks(engine: dict, note: str) -> str:
    used, cap = engine.get("blocks_used"), engine.get("blocks_capacity")
    if used is None or cap is None:
        return note or "n/a (dense box)"
    return f"{_med(used, '.0f')} of {_med(cap, '.0f')}" + (f" ({note})" if note else "")


def format_table(summary: dict, info: dict) -> str:
    """The markdown report: headline table (speed, memory, accuracy, then every setting of both
    engines), vkfusion stage table, machine line."""
    vk, o3 = summary["vkfusion"], summary["open3d"]
    n_rounds = len(vk["fps"]["values"])
    s = info.get("settings", {})
    both = lambda key: s.get(key, ("?", "?"))  # noqa: E731  (vkfusion text, Open3D text)
    commit = info.get("vkfusion_commit")
    lines = [
        f"**vkfusion vs Open3D dense SLAM**: {info.get('sequence', '?')}, {vk['frames']} frames "
        f"{info.get('width', '?')}×{info.get('height', '?')}, {n_rounds} round{'s' if n_rounds != 1 else ''}"
        f"{f', vkfusion {commit}' if commit else ''}; median (min–max) over rounds",
        "",
        "| | vkfusion | Open3D |",
        "|---|---:|---:|",
        f"| frames per second: start-up, frames (image decoding included) and mesh extraction | "
        f"{_med(vk['fps'], '.2f')} | {_med(o3['fps'], '.2f')} |",
        f"| frames per second: the frame loop alone | {_med(vk.get('fusion_fps'), '.2f')} | "
        f"{_med(o3.get('fusion_fps'), '.2f')} |",
        f"| start-up / mesh extraction (s) | {_pair(vk, 'startup_s', 'mesh_s', '.2f')} | "
        f"{_pair(o3, 'startup_s', 'mesh_s', '.2f')} |",
        f"| **fps ratio vkfusion / Open3D**: whole run / frame loop | {_ratio(summary['fps_ratio'])} / "
        f"{_ratio(summary.get('fusion_fps_ratio'))} | |",
        f"| peak RSS (MiB) | {_med(vk['peak_rss_mib'], '.0f')} | {_med(o3['peak_rss_mib'], '.0f')} |",
        f"| peak RSS less the pool's unused blocks, estimate (MiB) | {_med(vk.get('rss_less_unused_mib'), '.0f')} "
        f"| {_med(o3.get('rss_less_unused_mib'), '.0f')} |",
        f"| map: blocks in use of the pool's capacity | {_blocks(vk, info.get('vkfusion_block', ''))} | "
        f"{_blocks(o3, info.get('open3d_block', ''))} |",
        f"| map: voxel memory in use / pool capacity (MiB) | {_pair(vk, 'map_used_mib', 'map_capacity_mib', '.0f')} "
        f"| {_pair(o3, 'map_used_mib', 'map_capacity_mib', '.0f')} |",
        f"| map: every buffer held (MiB) | {_med(vk.get('map_held_mib'), '.0f')} | "
        f"{_med(o3.get('map_held_mib'), '.0f')} |",
        f"| ATE RMSE (cm) | {_med(vk['ate_rmse_m'], '.2f', 100.0)} | {_med(o3['ate_rmse_m'], '.2f', 100.0)} |",
        f"| frames tracked | {vk['tracked']['min']:.0f}/{vk['frames']} | {o3['tracked']['min']:.0f}/{o3['frames']} |",
        f"| mesh vertices | {_med(vk.get('mesh_vertices'), '.0f')} | {_med(o3.get('mesh_vertices'), '.0f')} |",
        f"| mesh accuracy: median distance to the true surface (mm) | {_med(vk.get('mesh_accuracy_m'), '.2f', 1000.0)} "
        f"| {_med(o3.get('mesh_accuracy_m'), '.2f', 1000.0)} |",
        f"| mesh completeness: observed true surface within {COMPLETENESS_M * 100:g} cm of the mesh (%) | "
        f"{_med(vk.get('mesh_completeness'), '.1f', 100.0)} | {_med(o3.get('mesh_completeness'), '.1f', 100.0)} |",
        f"| first / last frame's depth within {REACH_VOXELS} voxels of the mesh (%) | "
        f"{_pair(vk, 'reach_first', 'reach_last', '.1f', 100.0)} | "
        f"{_pair(o3, 'reach_first', 'reach_last', '.1f', 100.0)} |",
    ]
    for key, label in (("fusion", "voxel, truncation"), ("depth", "depth range"), ("frames", "frames"),
                       ("weight_threshold", "mesh weight threshold"), ("color", f"colour: {info.get('color', '?')}"),
                       ("map", "map")):
        vk_text, o3_text = both(key)
        lines.append(f"| {label} | {vk_text} | {o3_text} |")
    lines += [
        "",
        "| vkfusion stage | GPU ms per frame (mean) |",
        "|---|---:|",
    ]
    stages = vk.get("stage_ms", {})
    lines += [f"| {k} | {v:.2f} |" for k, v in stages.items()]
    lines.append(f"| sum | {sum(stages.values()):.2f} |")
    lines += ["", f"Machine: {info.get('cpu_model', '?')}, {info.get('cpu_count', '?')} cores; "
                  f"Vulkan: {info.get('vulkan_device', '?')}; Open3D {info.get('open3d_version', '?')}."]
    return "\n".join(lines) + "\n"


def settings_rows(vk_config: dict, vk_min_weight: float, o3d_settings: dict, frames: int, color: bool,
                  vk_map: Optional[dict] = None) -> dict:
    """The settings rows of the table, {key: (vkfusion text, Open3D text)}: every value each engine
    ran with. vk_config: the FusionConfig fields given (defaults filled in by FusionConfig);
    o3d_settings: bench_open3d.DEFAULTS merged with the bench's; vk_map: the map's summary()."""
    from vkfusion.config import FusionConfig

    c = FusionConfig(**vk_config)
    o = {**O3D, **o3d_settings}
    trunc_vk, trunc_o3 = c.effective_truncation_m, o["trunc_voxel_multiplier"] * o["voxel_size"]
    fusion = lambda voxel, t: f"{1000 * voxel:.3g} mm, {t / voxel:.3g} voxels ({100 * t:.3g} cm)"  # noqa: E731
    w = o["surface_weight_thr"]
    vk_map = vk_map or {}
    if c.map == "sparse":
        map_vk = f"sparse, 8³ blocks grown on demand (pool capacity up to {vk_map.get('block_capacity', '?')} blocks)"
    else:
        map_vk = f"dense {'×'.join(map(str, vk_map.get('volume_resolution', c.volume_resolution)))} box"
    colour = "the data's colour images, decoded in the timed loop"
    return {
        "fusion": (fusion(c.voxel_size_m, trunc_vk), fusion(o["voxel_size"], trunc_o3)),
        "depth": (f"{c.depth_min_m:g}–{c.depth_max_m:g} m (nearer or farther depth invalid)",
                  f"integrate (0, {o['depth_max']:g}] m; raycast {o['depth_min']:g}–{o['depth_max']:g} m"),
        "frames": (str(frames), str(frames)),
        "weight_threshold": (f"min_weight {vk_min_weight:g}: cells with a corner weight ≤ {math.floor(w):g} skipped",
                             f"weight_threshold {w:g}: cells with a corner weight ≤ {w:g} skipped"),
        "color": (f"{colour} (FusionConfig color=True)" if color else "FusionConfig color=False",
                  colour if color else "a 0x0 colour image (the grid keeps its colour channel)"),
        "map": (map_vk, f"hashed {o['block_resolution']}³ blocks, {o['block_count']} preallocated ({o['device']})"),
    }


# --- sequences -------------------------------------------------------------------------------
def color_paths(loader, selected: Sequence[int]) -> list:
    """The colour image file of each selected frame of a loader opened with load_color=True: its
    `_color_files` (TUM, ICL-NUIM, Redwood) or, for frame folders (7-Scenes, SUN3D), the
    frame-NNNNNN.color.png|jpg beside each depth file. SystemExit where there is none."""
    from vkfusion.loaders.frame_folder import COLOR_SUFFIXES, FrameFolderLoader

    files = getattr(loader, "_color_files", None)
    if files:
        return [str(files[i]) for i in selected]
    if isinstance(loader, FrameFolderLoader):
        out = []
        for i in selected:
            depth = loader._depth_files[i]
            stem = depth.name[: -len(".depth.png")]
            found = [p for p in (depth.with_name(stem + suffix) for suffix in COLOR_SUFFIXES) if p.is_file()]
            if not found:
                raise SystemExit(f"{depth.with_name(stem + COLOR_SUFFIXES[0])}: no colour image (run with "
                                 f"--depth-only)")
            out.append(str(found[0]))
        return out
    raise SystemExit(f"{type(loader).__name__} has no colour image files to give Open3D (run with --depth-only)")


def open_sequence(sequence: str, frames: Optional[int], color: bool = False):
    """(loader, depth file paths, colour file paths or None) for a data folder; with color the
    loader reads each frame's colour image too (registered to depth or not)."""
    from vkfusion import loaders

    options = {"max_frames": frames} if frames else {}
    try:
        loader = loaders.open(sequence, load_color=color, **options)
    except TypeError:
        if color:
            raise SystemExit(f"{sequence}: its loader cannot read colour (run with --depth-only)")
        loader = loaders.open(sequence, **options)
    files = getattr(loader, "_depth_files", None)
    if files is None:
        raise SystemExit(f"{sequence}: {type(loader).__name__} has no depth image files to give Open3D")
    selected = loader._selected(loader._num_source_frames())
    return loader, [str(files[i]) for i in selected], color_paths(loader, selected) if color else None


def render_synthetic(n_frames: int, folder: Path, width: int = 640, height: int = 480):
    """Write vkfusion's synthetic room as a 7-Scenes folder (depth mm PNG, colour PNG, pose.txt,
    intrinsics); -> (folder, the room's true surface as a trimesh in the first camera's frame)."""
    from PIL import Image
    from vkfusion.loaders import SyntheticLoader

    loader = SyntheticLoader(n_frames=n_frames, width=width, height=height)
    folder.mkdir(parents=True, exist_ok=True)
    np.savetxt(folder / "camera-intrinsics.txt", loader.intrinsics.K)
    for frame in loader:
        mm = np.where(frame.depth_m > 0, np.round(frame.depth_m * 1000.0), 0).clip(0, 65534).astype(np.uint16)
        Image.fromarray(mm).save(folder / f"frame-{frame.index:06d}.depth.png")
        if frame.color is not None:
            Image.fromarray(frame.color).save(folder / f"frame-{frame.index:06d}.color.png")
        np.savetxt(folder / f"frame-{frame.index:06d}.pose.txt", frame.T_world_cam_gt)
    return folder, loader.sequence.true_mesh_cam0()


def ground_truth(loader) -> tuple[list, list]:
    """(ground-truth camera-to-world poses of every frame (None where absent), [first, last] depth in
    metres); reads the whole sequence once, which also puts the files in the page cache before the
    timed runs."""
    poses, ends = [], []
    for f in loader:
        poses.append(f.T_world_cam_gt)
        ends = [ends[0] if ends else f.depth_m, f.depth_m]
    return poses, ends


def mesh_reach(mesh_path: Path, ends: list, intrinsics, poses: np.ndarray, tolerance_m: float,
               depth_max_m: float) -> dict:
    """Is anything cut off? For the first and the last frame: the share of its depth points in
    (0.1 m, depth_max_m], placed with the engine's own pose, that lie within tolerance_m of the mesh."""
    import trimesh
    from vkfusion.eval.mesh_coverage import fraction_near_mesh, frame_points

    mesh = trimesh.load(mesh_path, force="mesh")
    shares = [fraction_near_mesh(frame_points(depth, intrinsics, poses[i], 0.1, depth_max_m), mesh, tolerance_m)
              for depth, i in zip(ends, (0, -1))]
    return {"reach_first": shares[0], "reach_last": shares[1]}


def ate_rmse(gt: Sequence[Optional[np.ndarray]], poses: np.ndarray) -> Optional[float]:
    """ATE RMSE (m, SE(3)-aligned) of index-matched poses over frames with ground truth; None if < 3."""
    from vkfusion.eval.metrics import ate

    poses = np.asarray(poses)
    if len(gt) != len(poses):
        raise ValueError(f"{len(poses)} estimated poses for {len(gt)} ground-truth frames")
    keep = [i for i, T in enumerate(gt) if T is not None]
    if len(keep) < 3:
        return None
    t = np.asarray(keep, dtype=np.float64)
    return ate((t, np.stack([gt[i] for i in keep])), (t, poses[keep]))["rmse"]


# --- the engines' subprocesses ------------------------------------------------------------------
def run_vkfusion(spec: dict) -> dict:
    """KinectFusion over the spec's sequence; wall clock from before KinectFusion is created to after
    the mesh is extracted at spec["min_weight"] (image decoding included), with its parts startup_s,
    fusion_s (the frame loop) and mesh_s; then the mesh is written, untimed, to spec["mesh_path"]."""
    import trimesh

    from vkfusion.config import FusionConfig
    from vkfusion.fusion import KinectFusion
    from vkfusion.marching_cubes import extract_mesh, extract_sparse_mesh

    color = bool(spec.get("color", False))
    loader, files, colors = open_sequence(spec["sequence"], spec.get("frames"), color=color)
    if files != spec["depth_files"] or colors != spec.get("color_files"):
        raise SystemExit("vkfusion child: the loader selected other frames than the parent")
    config = FusionConfig(**spec["vkfusion_config"])
    if config.weighting != "constant":
        raise SystemExit("vkfusion child: the weight threshold assumes constant weighting (1 per observation)")
    min_weight = float(spec["min_weight"])
    poses, stages, tracked = [], [], 0
    start = time.perf_counter()
    fusion = KinectFusion(loader.intrinsics, config)
    started = time.perf_counter()
    for frame in loader:
        result = fusion.process(frame)
        poses.append(result.T_world_cam)
        stages.append(result.stage_ms)
        tracked += bool(result.tracked)
        if spec.get("progress") and len(poses) % 50 == 0:
            print(f"  vkfusion {len(poses)}/{len(files)} {len(poses) / (time.perf_counter() - started):.2f} fps",
                  file=sys.stderr, flush=True)
    fused = time.perf_counter()
    volume = fusion.volume
    if config.map == "sparse":
        mesh = extract_sparse_mesh(volume.native.map, min_weight, context=fusion.context)
    else:
        mesh = extract_mesh(volume.grid, min_weight, context=fusion.context)
    done = time.perf_counter()
    if fusion.color_frames == 0:  # as KinectFusion.extract_mesh: no colour was written
        mesh.visual = trimesh.visual.ColorVisuals(mesh)
    mesh.export(spec["mesh_path"])
    n = len(poses)
    summary = volume.summary()
    pool = int(volume.native.map.capacity) if config.map == "sparse" else None
    wall, loop = done - start, fused - started
    return {"engine": "vkfusion", "frames": n, "wall_s": wall, "startup_s": started - start, "fusion_s": loop,
            "mesh_s": done - fused, "fps": n / wall if wall > 0 else 0.0, "fusion_fps": n / loop if loop > 0 else 0.0,
            "poses": np.asarray(poses).tolist(), "tracked": tracked, "stage_ms": stage_means(stages),
            "vulkan_device": fusion.device_name, "skipped": len(loader.skipped), "map": summary,
            "memory": vkfusion_memory(summary, pool, config.color), "color_frames": fusion.color_frames,
            "mesh_vertices": len(mesh.vertices), "min_weight": min_weight, "peak_rss_mib": peak_rss_mib()}


VIEW_M = 1.0  # trajectory_alignment also fits the point this far ahead of each camera


def trajectory_alignment(gt: Sequence[np.ndarray], poses: np.ndarray, view_m: float = VIEW_M) -> np.ndarray:
    """4x4 SE(3) that maps an engine's world (its first camera) onto the first ground-truth camera's
    frame: the Umeyama fit of its camera positions and of the points view_m ahead of each camera
    (centre + view_m x optical axis) to the ground truth's. The points ahead fix the rotation where
    the positions alone do not (a short or straight camera path leaves the rotation about it free,
    which would turn a mesh away from the true surface); they are where the mesh is."""
    from vkfusion.eval.metrics import umeyama_se3

    gt0_inv = np.linalg.inv(gt[0])
    gt_rel = np.stack([gt0_inv @ T for T in gt])
    est = np.asarray(poses)

    def points(T: np.ndarray) -> np.ndarray:
        return np.concatenate([T[:, :3, 3], T[:, :3, 3] + view_m * T[:, :3, 2]])

    return umeyama_se3(points(est), points(gt_rel))


def observed_surface(true_mesh, loader, depth_max_m: float, spacing_m: float = 0.01, every: int = 10) -> np.ndarray:
    """(N, 3) points sampled every spacing_m on the true surface (first camera's frame) that the
    sequence observed: some every-th frame measured depth within COMPLETENESS_M of the point where
    it projects, with depth <= depth_max_m (ground-truth poses place the frames)."""
    import trimesh

    n = max(1000, int(true_mesh.area / spacing_m**2))
    samples, _ = trimesh.sample.sample_surface_even(true_mesh, n, seed=0)
    seen = np.zeros(len(samples), bool)
    k, T0_inv = loader.intrinsics, None
    for i, frame in enumerate(loader):
        if i % every or frame.T_world_cam_gt is None:
            continue
        T0_inv = np.linalg.inv(frame.T_world_cam_gt) if T0_inv is None else T0_inv
        T_cam = np.linalg.inv(T0_inv @ frame.T_world_cam_gt)
        p = samples @ T_cam[:3, :3].T + T_cam[:3, 3]
        z = np.where(p[:, 2] > 1e-6, p[:, 2], np.nan)
        u = np.round(k.fx * p[:, 0] / z + k.cx)
        v = np.round(k.fy * p[:, 1] / z + k.cy)
        inside = (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height) & (z <= depth_max_m)
        depth = frame.depth_m
        d = np.zeros(len(samples))
        d[inside] = depth[v[inside].astype(int), u[inside].astype(int)]
        seen |= inside & (d > 0) & (np.abs(d - z) <= COMPLETENESS_M)
    return samples[seen]


def mesh_quality(mesh_path: Path, true_mesh, observed: np.ndarray, T_align: np.ndarray) -> dict:
    """Accuracy (median distance of the mesh's vertices to the true surface, m) and completeness
    (share of the `observed` true-surface points within COMPLETENESS_M of the mesh), the mesh
    placed by T_align (trajectory_alignment) in the true surface's frame."""
    import trimesh
    from scipy.spatial import cKDTree

    mesh = trimesh.load(mesh_path, force="mesh")
    if len(mesh.vertices) == 0:
        return {"mesh_accuracy_m": None, "mesh_completeness": 0.0}
    mesh.apply_transform(T_align)
    vertices = np.asarray(mesh.vertices)
    _, accuracy, _ = trimesh.proximity.closest_point(true_mesh, vertices[:: max(1, len(vertices) // 200000)])
    near = trimesh.sample.sample_surface(mesh, 4 * len(observed), seed=1)[0] if len(mesh.faces) else vertices
    distance, _ = cKDTree(np.concatenate([near, vertices])).query(observed)
    return {"mesh_accuracy_m": float(np.median(accuracy)), "mesh_completeness": float(np.mean(distance <= COMPLETENESS_M))}


def run_child(engine: str, spec_path: Path, result_path: Path) -> dict:
    """Run one engine in a fresh Python process and return its result."""
    env = dict(os.environ)
    if engine == "vkfusion":
        env["OPENBLAS_NUM_THREADS"] = "1"
        cmd = [sys.executable, str(TOOLS / "bench.py"), "--child", str(spec_path), str(result_path)]
    else:
        cmd = [sys.executable, str(TOOLS / "bench_open3d.py"), "--spec", str(spec_path), "--result", str(result_path)]
    if result_path.exists():
        result_path.unlink()
    done = subprocess.run(cmd, env=env)
    if done.returncode != 0 or not result_path.exists():
        raise SystemExit(f"{engine} run failed (exit status {done.returncode}): {' '.join(cmd)}")
    return json.loads(result_path.read_text())


def machine_info() -> dict:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    return {"cpu_model": cpu_model(text), "cpu_count": os.cpu_count(),
            "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "platform": platform.platform(), "python": platform.python_version()}


def git_commit() -> Optional[str]:
    """Short HEAD commit, with "+local changes" when tracked files differ from it; None without git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=TOOLS, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=TOOLS,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return f"{head}+local changes" if dirty else head


def bench(sequence: str, frames: Optional[int], rounds: int, out: Path, voxel_m: float, truncation_voxels: float,
          depth_max_m: float, map_kind: str, progress: bool, label: Optional[str] = None, true_mesh=None,
          weight_threshold: float = WEIGHT_THRESHOLD, color: bool = True) -> dict:
    from vkfusion.config import FusionConfig

    out.mkdir(parents=True, exist_ok=True)
    loader, files, _ = open_sequence(sequence, frames)  # depth only: ground truth and scores
    color_files = open_sequence(sequence, frames, color=True)[2] if color else None
    k = loader.intrinsics
    print(f"{sequence}: {len(files)} frames {k.width}x{k.height}, depth scale {loader.depth_scale:g}, colour "
          f"{'integrated by both' if color else 'integrated by neither'}, mesh weight threshold {weight_threshold:g}",
          flush=True)
    gt, ends = ground_truth(loader)
    observed = None if true_mesh is None else observed_surface(true_mesh, loader, depth_max_m)
    truncation_m = truncation_voxels * voxel_m
    vk_config = {"map": map_kind, "voxel_size_m": voxel_m, "truncation_m": truncation_m, "depth_max_m": depth_max_m,
                 "color": color}
    min_weight = vkfusion_min_weight(weight_threshold, FusionConfig(**vk_config).max_weight)
    o3d_settings = {"voxel_size": voxel_m, "trunc_voxel_multiplier": truncation_voxels, "depth_max": depth_max_m,
                    "surface_weight_thr": weight_threshold}
    spec = {"sequence": str(sequence), "frames": frames, "depth_files": files, "color_files": color_files,
            "color": color, "depth_scale": loader.depth_scale,
            "intrinsics": [k.width, k.height, k.fx, k.fy, k.cx, k.cy], "progress": progress,
            "vkfusion_config": vk_config, "min_weight": min_weight, "open3d_settings": o3d_settings}
    spec_path = out / "bench_spec.json"
    results = []
    for r in range(rounds):
        order = ENGINES if r % 2 == 0 else ENGINES[::-1]
        got = {}
        for engine in order:
            spec["mesh_path"] = str(out / f"mesh_{engine}.ply")
            spec_path.write_text(json.dumps(spec))
            res = run_child(engine, spec_path, out / f"result_{engine}.json")
            res["ate_rmse_m"] = ate_rmse(gt, res["poses"])
            res.update(mesh_reach(Path(spec["mesh_path"]), ends, k, np.asarray(res["poses"]), REACH_VOXELS * voxel_m,
                                  depth_max_m))
            write_tum(out / f"trajectory_{engine}.txt", frame_time_s(np.arange(len(res["poses"]))),
                      np.asarray(res["poses"]))
            if true_mesh is not None:
                res.update(mesh_quality(Path(spec["mesh_path"]), true_mesh, observed,
                                        trajectory_alignment(gt, res["poses"])))
            ate = res["ate_rmse_m"]
            mem = res["memory"]
            quality = (f", mesh accuracy {1000 * res['mesh_accuracy_m']:.2f} mm, completeness "
                       f"{100 * res['mesh_completeness']:.1f} %" if res.get("mesh_accuracy_m") is not None else "")
            print(f"round {r + 1}/{rounds} {engine}: {res['fps']:.2f} fps whole run ({res['startup_s']:.2f} s "
                  f"start-up, "
                  f"{res['fusion_fps']:.2f} fps frame loop, {res['mesh_s']:.2f} s mesh), peak RSS "
                  f"{res['peak_rss_mib']:.0f} MiB, map {mem['used_bytes'] / MIB:.0f} MiB in use of "
                  f"{mem['capacity_bytes'] / MIB:.0f} MiB pool, ATE {'n/a' if ate is None else f'{100 * ate:.2f} cm'}, "
                  f"tracked {res['tracked']}/{res['frames']}{quality}", flush=True)
            got[engine] = res
        results.append(got)
    summary = summarize(results)
    info = machine_info()
    vk_res, o3_res = results[0]["vkfusion"], results[0]["open3d"]
    vk_mem, o3_mem = vk_res["memory"], o3_res["memory"]
    if color and vk_res.get("color_frames") != vk_res["frames"]:
        print(f"warning: vkfusion integrated colour in {vk_res.get('color_frames')} of {vk_res['frames']} frames",
              flush=True)
    info.update({"sequence": label or Path(sequence).name,
                 "width": k.width, "height": k.height,
                 "vulkan_device": vk_res["vulkan_device"],
                 "open3d_version": o3_res["open3d_version"], "vkfusion_commit": git_commit(),
                 "settings": settings_rows(vk_config, min_weight, o3d_settings, len(files), color, vk_res["map"]),
                 "color": "integrated by both" if color else "integrated by neither (--depth-only)",
                 "vkfusion_block": "" if vk_mem["blocks_used"] is None else
                                   f"8³, {vk_mem['block_bytes'] // 1024} KiB each",
                 "open3d_block": f"{O3D['block_resolution']}³, {o3_mem['block_bytes'] // 1024} KiB each"})
    table = format_table(summary, info)
    (out / "bench.md").write_text(table)
    report = {"machine": info, "sequence": label or str(sequence), "frames": len(files), "rounds": rounds,
              "summary": summary, "vkfusion_config": vk_config, "vkfusion_min_weight": min_weight,
              "open3d_settings": {**O3D, **o3d_settings}, "weight_threshold": weight_threshold, "color": color,
              "open3d_color": o3_res["color"],
              "per_round": [{e: {k_: v for k_, v in res.items() if k_ != "poses"} for e, res in rr.items()}
                            for rr in results]}
    (out / "bench.json").write_text(json.dumps(report, indent=2))
    for e in ENGINES:
        (out / f"result_{e}.json").unlink(missing_ok=True)
    return {"table": table, "report": report}


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        result = run_vkfusion(json.loads(Path(sys.argv[2]).read_text()))
        Path(sys.argv[3]).write_text(json.dumps(result))
        return
    from vkfusion.config import FusionConfig, default_truncation_m

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence", help="data folder, or 'synthetic'")
    ap.add_argument("--frames", type=int, default=None,
                    help=f"first N frames (default: all; synthetic: {SYNTHETIC_DEFAULT_FRAMES})")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    ap.add_argument("--voxel", type=float, default=OPEN3D_VOXEL_M, help="voxel edge in metres for both (default 3/512)")
    ap.add_argument("--truncation-voxels", type=float, default=None,
                    help="truncation in voxels for both (default vkfusion's default truncation at --voxel)")
    ap.add_argument("--depth-max", type=float, default=FusionConfig().depth_max_m,
                    help="ignore depth beyond M metres, both engines (default FusionConfig's)")
    ap.add_argument("--weight-threshold", type=float, default=WEIGHT_THRESHOLD,
                    help=f"mesh cells with a corner weight <= W are skipped, both engines (default Open3D's "
                         f"{WEIGHT_THRESHOLD:g})")
    ap.add_argument("--depth-only", action="store_true",
                    help="integrate no colour in either engine (default: both integrate the data's colour images)")
    ap.add_argument("--map", choices=("sparse", "dense"), default="sparse", help="vkfusion's map (default sparse)")
    ap.add_argument("--progress", action="store_true", help="print frame rates every 50 frames")
    args = ap.parse_args()
    if args.rounds < 1 or (args.frames is not None and args.frames < 3):
        ap.error("need --rounds >= 1 and --frames >= 3")
    try:
        vkfusion_min_weight(args.weight_threshold, FusionConfig().max_weight)
    except ValueError as e:
        ap.error(str(e))
    truncation_voxels = args.truncation_voxels or default_truncation_m(args.voxel) / args.voxel
    out = Path(args.out)
    common = dict(rounds=args.rounds, out=out, voxel_m=args.voxel, truncation_voxels=truncation_voxels,
                  depth_max_m=args.depth_max, map_kind=args.map, progress=args.progress,
                  weight_threshold=args.weight_threshold, color=not args.depth_only)
    if args.sequence == "synthetic":
        n = args.frames or SYNTHETIC_DEFAULT_FRAMES
        with tempfile.TemporaryDirectory(prefix="vkfusion-bench-synthetic-") as tmp:
            t = time.perf_counter()
            folder, true_mesh = render_synthetic(n, Path(tmp) / "synthetic-room")
            print(f"rendered {n} synthetic frames to {folder} in {time.perf_counter() - t:.0f} s", flush=True)
            result = bench(str(folder), n, label=f"synthetic room ({n} frames rendered to PNG)",
                           true_mesh=true_mesh, **common)
    else:
        result = bench(args.sequence, args.frames, **common)
    print()
    print(result["table"], end="")
    print(f"\nwrote {out / 'bench.md'} and {out / 'bench.json'}")


if __name__ == "__main__":
    main()
