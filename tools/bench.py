"""vkfusion vs Open3D dense SLAM on the same frames at the same voxel size, truncation and depth range:
speed, per-stage GPU time, memory, accuracy, and mesh quality where the scene's true surface is known.

    OPENBLAS_NUM_THREADS=1 python tools/bench.py SEQUENCE [--frames N] [--rounds R] [--voxel M]
        [--truncation-voxels T] [--depth-max M] [--map sparse|dense] [--out DIR]

SEQUENCE is a data folder (any format vkfusion.loaders.open reads, e.g. a 7-Scenes sequence) or
`synthetic` (vkfusion's synthetic room, N frames at 640x480, default 300), which is rendered once
to a temporary 7-Scenes-layout folder of 16-bit millimetre PNGs so that both engines decode files.
Each of the R rounds (default 3) runs each engine once, in its own subprocess (so the peak RSS,
VmHWM of the child, is that engine's alone), alternating which goes first. Both time the
whole sequence by wall clock with the depth PNG decoding inside the loop, from before the engine
is created (its start-up counts) to after the last frame; the mesh is extracted afterwards,
untimed, for the quality figures.

Like with like: both engines fuse with voxel edge --voxel (default Open3D's 3/512 m), truncation
--truncation-voxels voxels (default vkfusion's default truncation at that voxel size, 4 voxels
and at least 2.5 cm, expressed in voxels) and depths up to --depth-max (default FusionConfig's);
every value is printed in the table. Nothing from ground truth shapes either run: vkfusion runs
FusionConfig defaults otherwise (the sparse map; --map dense for the dense box placed by the
defaults), Open3D its dense_slam example (tools/bench_open3d.py). Ground truth only scores: ATE
(vkfusion.eval.metrics.ate, SE(3)-aligned, index-matched frames) and, for the synthetic room, mesh
accuracy (median distance of the mesh's vertices to the true surface) and completeness (share of
the points sampled on the true surface every 1 cm that the frames observed, i.e. that some 10th
frame measured within 2 cm, which lie within 2 cm of the mesh), each mesh placed
by the SE(3) that aligns its engine's trajectory to the ground truth (as ATE does), so that an
early tracking offset is not counted a second time as a mesh error. Nothing cut off: the share of
the first and the last frame's depth points, placed with the engine's own poses, within 2 voxels of
its mesh (where drift between visits moves a surface, or the sensor's noise at range exceeds 2
voxels, this falls below 100 % with nothing cut off). Each engine's last-round trajectory is
written to DIR/trajectory_<engine>.txt (TUM format, frame / 30 Hz) beside DIR/mesh_<engine>.ply.
Prints a markdown table and writes DIR/bench.md and DIR/bench.json (every number, per round,
and the machine: CPU model, cores, Vulkan device, Open3D version).
"""
from __future__ import annotations

import argparse
import json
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

from bench_open3d import DEFAULTS as O3D, peak_rss_mib
from vkfusion.io.trajectory import frame_time_s, write_tum
from vkfusion.run import stage_means

TOOLS = Path(__file__).resolve().parent
OPEN3D_VOXEL_M = 3.0 / 512  # Open3D's dense_slam default voxel (its default_config.yml writes 0.0058)
SYNTHETIC_DEFAULT_FRAMES = 300
COMPLETENESS_M = 0.02  # a true-surface point counts as reconstructed within this distance of the mesh
REACH_VOXELS = 2  # a measured depth point counts as in the map within this many voxels of the mesh
ENGINES = ("vkfusion", "open3d")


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


def summarize(rounds: Sequence[dict]) -> dict:
    """rounds: [{"vkfusion": result, "open3d": result}, ...] with fps, peak_rss_mib, ate_rmse_m,
    tracked, frames (and stage_ms for vkfusion) -> medians and spreads per engine, the fps ratio."""
    out: dict = {}
    for engine in ENGINES:
        rs = [r[engine] for r in rounds]
        e = {"fps": spread([r["fps"] for r in rs]), "peak_rss_mib": spread([r["peak_rss_mib"] for r in rs]),
             "frames": rs[0]["frames"], "tracked": spread([r["tracked"] for r in rs])}
        for key in ("ate_rmse_m", "mesh_accuracy_m", "mesh_completeness", "reach_first", "reach_last"):
            values = [r.get(key) for r in rs]
            e[key] = spread(values) if all(v is not None for v in values) else None
        if engine == "vkfusion":
            stages = sorted({k for r in rs for k in r["stage_ms"]})
            e["stage_ms"] = {k: statistics.median([r["stage_ms"][k] for r in rs if k in r["stage_ms"]])
                             for k in stages}
        out[engine] = e
    out["fps_ratio"] = spread([r["vkfusion"]["fps"] / r["open3d"]["fps"] for r in rounds])
    return out


def _med(s: Optional[dict], fmt: str, scale: float = 1.0) -> str:
    if s is None:
        return "n/a"
    med, lo, hi = (scale * s[k] for k in ("median", "min", "max"))
    if len(s["values"]) == 1:
        return format(med, fmt)
    return f"{format(med, fmt)} ({format(lo, fmt)}–{format(hi, fmt)})"


def _pair(engine: dict) -> str:
    return f"{_med(engine.get('reach_first'), '.1f', 100.0)} / {_med(engine.get('reach_last'), '.1f', 100.0)}"


def format_table(summary: dict, info: dict) -> str:
    """The markdown report: headline table, vkfusion stage table, machine line."""
    vk, o3 = summary["vkfusion"], summary["open3d"]
    n_rounds = len(vk["fps"]["values"])
    ratio = summary["fps_ratio"]
    lines = [
        f"**vkfusion vs Open3D dense SLAM**: {info.get('sequence', '?')}, {vk['frames']} frames "
        f"{info.get('width', '?')}×{info.get('height', '?')}, {n_rounds} round{'s' if n_rounds != 1 else ''}; "
        f"median (min–max) over rounds",
        "",
        "| | vkfusion | Open3D |",
        "|---|---:|---:|",
        f"| frames per second (PNG decoding included) | {_med(vk['fps'], '.2f')} | {_med(o3['fps'], '.2f')} |",
        f"| peak RSS (MiB) | {_med(vk['peak_rss_mib'], '.0f')} | {_med(o3['peak_rss_mib'], '.0f')} |",
        f"| ATE RMSE (cm) | {_med(vk['ate_rmse_m'], '.2f', 100.0)} | {_med(o3['ate_rmse_m'], '.2f', 100.0)} |",
        f"| frames tracked | {vk['tracked']['min']:.0f}/{vk['frames']} | {o3['tracked']['min']:.0f}/{o3['frames']} |",
        f"| mesh accuracy: median distance to the true surface (mm) | {_med(vk.get('mesh_accuracy_m'), '.2f', 1000.0)} "
        f"| {_med(o3.get('mesh_accuracy_m'), '.2f', 1000.0)} |",
        f"| mesh completeness: observed true surface within {COMPLETENESS_M * 100:g} cm of the mesh (%) | "
        f"{_med(vk.get('mesh_completeness'), '.1f', 100.0)} | {_med(o3.get('mesh_completeness'), '.1f', 100.0)} |",
        f"| first / last frame's depth within {REACH_VOXELS} voxels of the mesh (%) | {_pair(vk)} | {_pair(o3)} |",
        f"| voxel, truncation, depth range (both) | {info.get('fusion', '?')} | |",
        f"| map | {info.get('vkfusion_volume', '?')} | {info.get('open3d_volume', '?')} |",
        f"| **fps ratio vkfusion / Open3D** | **{ratio['median']:.2f}** (min–max {ratio['min']:.2f}–{ratio['max']:.2f}) | |",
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


# --- sequences -------------------------------------------------------------------------------
def open_sequence(sequence: str, frames: Optional[int]):
    """(loader, depth file paths) for a data folder; colour is not read (both engines use depth only)."""
    from vkfusion import loaders

    options = {"max_frames": frames} if frames else {}
    try:
        loader = loaders.open(sequence, load_color=False, **options)
    except TypeError:
        loader = loaders.open(sequence, **options)
    files = getattr(loader, "_depth_files", None)
    if files is None:
        raise SystemExit(f"{sequence}: {type(loader).__name__} has no depth image files to give Open3D")
    selected = loader._selected(loader._num_source_frames())
    return loader, [str(files[i]) for i in selected]


def render_synthetic(n_frames: int, folder: Path, width: int = 640, height: int = 480):
    """Write vkfusion's synthetic room as a 7-Scenes folder (depth mm PNG, pose.txt, intrinsics);
    -> (folder, the room's true surface as a trimesh in the first camera's frame, both engines' world)."""
    from PIL import Image
    from vkfusion.loaders import SyntheticLoader

    loader = SyntheticLoader(n_frames=n_frames, width=width, height=height)
    folder.mkdir(parents=True, exist_ok=True)
    np.savetxt(folder / "camera-intrinsics.txt", loader.intrinsics.K)
    for frame in loader:
        mm = np.where(frame.depth_m > 0, np.round(frame.depth_m * 1000.0), 0).clip(0, 65534).astype(np.uint16)
        Image.fromarray(mm).save(folder / f"frame-{frame.index:06d}.depth.png")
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
    the last frame (PNG decoding included); then the mesh, untimed, to spec["mesh_path"]."""
    from vkfusion.config import FusionConfig
    from vkfusion.fusion import KinectFusion

    loader, files = open_sequence(spec["sequence"], spec.get("frames"))
    if files != spec["depth_files"]:
        raise SystemExit("vkfusion child: the loader selected other frames than the parent")
    poses, stages, tracked = [], [], 0
    start = time.perf_counter()
    fusion = KinectFusion(loader.intrinsics, FusionConfig(**spec["vkfusion_config"]))
    for frame in loader:
        result = fusion.process(frame)
        poses.append(result.T_world_cam)
        stages.append(result.stage_ms)
        tracked += bool(result.tracked)
        if spec.get("progress") and len(poses) % 50 == 0:
            print(f"  vkfusion {len(poses)}/{len(files)} {len(poses) / (time.perf_counter() - start):.2f} fps",
                  file=sys.stderr, flush=True)
    wall = time.perf_counter() - start
    n = len(poses)
    fusion.extract_mesh().export(spec["mesh_path"])
    return {"engine": "vkfusion", "frames": n, "wall_s": wall, "fps": n / wall if wall > 0 else 0.0,
            "poses": np.asarray(poses).tolist(), "tracked": tracked, "stage_ms": stage_means(stages),
            "vulkan_device": fusion.device_name, "skipped": len(loader.skipped), "map": fusion.volume.summary(),
            "peak_rss_mib": peak_rss_mib()}


def trajectory_alignment(gt: Sequence[np.ndarray], poses: np.ndarray) -> np.ndarray:
    """4x4 SE(3) that maps an engine's world (its first camera) onto the first ground-truth camera's
    frame: the Umeyama fit of its camera positions to the ground truth's, as ATE aligns them."""
    from vkfusion.eval.metrics import umeyama_se3

    gt0_inv = np.linalg.inv(gt[0])
    p_gt = np.stack([(gt0_inv @ T)[:3, 3] for T in gt])
    return umeyama_se3(np.asarray(poses)[:, :3, 3], p_gt)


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
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=TOOLS, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def bench(sequence: str, frames: Optional[int], rounds: int, out: Path, voxel_m: float, truncation_voxels: float,
          depth_max_m: float, map_kind: str, progress: bool, label: Optional[str] = None, true_mesh=None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    loader, files = open_sequence(sequence, frames)
    k = loader.intrinsics
    print(f"{sequence}: {len(files)} frames {k.width}x{k.height}, depth scale {loader.depth_scale:g}", flush=True)
    gt, ends = ground_truth(loader)
    observed = None if true_mesh is None else observed_surface(true_mesh, loader, depth_max_m)
    truncation_m = truncation_voxels * voxel_m
    vk_config = {"map": map_kind, "voxel_size_m": voxel_m, "truncation_m": truncation_m, "depth_max_m": depth_max_m,
                 "color": False}
    o3d_settings = {"voxel_size": voxel_m, "trunc_voxel_multiplier": truncation_voxels, "depth_max": depth_max_m}
    spec = {"sequence": str(sequence), "frames": frames, "depth_files": files, "depth_scale": loader.depth_scale,
            "intrinsics": [k.width, k.height, k.fx, k.fy, k.cx, k.cy], "progress": progress,
            "vkfusion_config": vk_config, "open3d_settings": o3d_settings}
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
            quality = (f", mesh accuracy {1000 * res['mesh_accuracy_m']:.2f} mm, completeness "
                       f"{100 * res['mesh_completeness']:.1f} %" if res.get("mesh_accuracy_m") is not None else "")
            print(f"round {r + 1}/{rounds} {engine}: {res['fps']:.2f} fps, peak RSS {res['peak_rss_mib']:.0f} MiB, "
                  f"ATE {'n/a' if ate is None else f'{100 * ate:.2f} cm'}, tracked {res['tracked']}/{res['frames']}"
                  f"{quality}", flush=True)
            got[engine] = res
        results.append(got)
    summary = summarize(results)
    info = machine_info()
    vk_map = results[0]["vkfusion"]["map"]
    map_text = (f"sparse 8³ blocks grown on demand ({vk_map['allocated_blocks']} blocks, "
                f"{vk_map['map_memory_bytes'] / 2**20:.0f} MiB device memory)" if vk_map["map"] == "sparse" else
                f"dense {'×'.join(map(str, vk_map['volume_resolution']))} box (FusionConfig placement)")
    info.update({"sequence": label or Path(sequence).name,
                 "width": k.width, "height": k.height,
                 "vulkan_device": results[0]["vkfusion"]["vulkan_device"],
                 "open3d_version": results[0]["open3d"]["open3d_version"], "vkfusion_commit": git_commit(),
                 "fusion": f"{1000 * voxel_m:.3g} mm, {truncation_voxels:.3g} voxels ({100 * truncation_m:.3g} cm), "
                           f"depth up to {depth_max_m:g} m",
                 "vkfusion_volume": map_text,
                 "open3d_volume": f"hashed {O3D['block_resolution']}³ blocks ×{O3D['block_count']}"})
    table = format_table(summary, info)
    (out / "bench.md").write_text(table)
    report = {"machine": info, "sequence": label or str(sequence), "frames": len(files), "rounds": rounds,
              "summary": summary, "vkfusion_config": vk_config, "open3d_settings": {**O3D, **o3d_settings},
              "open3d_color": results[0]["open3d"]["color"],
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
    ap.add_argument("--map", choices=("sparse", "dense"), default="sparse", help="vkfusion's map (default sparse)")
    ap.add_argument("--progress", action="store_true", help="print frame rates every 50 frames")
    args = ap.parse_args()
    if args.rounds < 1 or (args.frames is not None and args.frames < 3):
        ap.error("need --rounds >= 1 and --frames >= 3")
    truncation_voxels = args.truncation_voxels or default_truncation_m(args.voxel) / args.voxel
    out = Path(args.out)
    common = dict(rounds=args.rounds, out=out, voxel_m=args.voxel, truncation_voxels=truncation_voxels,
                  depth_max_m=args.depth_max, map_kind=args.map, progress=args.progress)
    if args.sequence == "synthetic":
        n = args.frames or SYNTHETIC_DEFAULT_FRAMES
        with tempfile.TemporaryDirectory(prefix="vkfusion-bench-synthetic-") as tmp:
            t = time.perf_counter()
            folder, true_mesh = render_synthetic(n, Path(tmp) / "synthetic-room")
            print(f"rendered {n} synthetic frames to {folder} in {time.perf_counter() - t:.0f} s", flush=True)
            result = bench(str(folder), n, label=f"synthetic room ({n} frames rendered to 16-bit PNG)",
                           true_mesh=true_mesh, **common)
    else:
        result = bench(args.sequence, args.frames, **common)
    print()
    print(result["table"], end="")
    print(f"\nwrote {out / 'bench.md'} and {out / 'bench.json'}")


if __name__ == "__main__":
    main()
