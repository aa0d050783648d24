"""The house under a device memory budget: fuse a house walk with its true poses, sample the map's
device and host memory after every frame, stream the mesh out, score it against the scene.

    OPENBLAS_NUM_THREADS=1 python tools/house_budget.py DATA --voxel 0.01 --budget-mb 256 --out DIR
        [--stride K] [--frames N]

DATA: a folder written by tools/make_house.py (its groundtruth.txt holds the true poses in the
scene frame, which vkfusion.synthetic.house_scene(layout) describes; the layout is the one its
house.json names). --budget-mb 0 fuses without a budget. Writes DIR/memory.csv (frame,
device_bytes, host_bytes, budget_bytes; for tools/plot_memory.py), DIR/mesh.ply and
DIR/result.json: peak device bytes (sampled after every frame), host bytes, blocks swapped out and
in, dropped blocks, fps, and the mesh scored against the scene: the median |SDF| of (a million of)
the mesh's vertices (the scene's SDF is the exact distance to its surface in free space) and
completeness, the share of points sampled on the true surface that the
trajectory's frames observed (within the depth range, not occluded) with a mesh vertex within
--tolerance (default 2 voxels). Ground truth only places the frames and scores; nothing from it
shapes the map but the poses the fusion is given, as the must-show asks ("fused with its true
poses").
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vkfusion.loaders import open as open_data  # noqa: E402
from vkfusion.maps import SparseTSDFVolume  # noqa: E402
from vkfusion.synthetic.house import house_scene, house_true_mesh, layout_of_folder  # noqa: E402

DEPTH_MAX_M = 5.0


def fuse(data: Path, voxel_m: float, budget_mb: float, stride: int, frames: int | None, out: Path) -> dict:
    budget = int(budget_mb * 2**20) if budget_mb > 0 else None
    vol = SparseTSDFVolume(voxel_m, color=True, device_budget_bytes=budget)
    rows, poses = [], []
    start = time.perf_counter()
    fx_fy_cx_cy = None
    if (data / "intrinsics.txt").exists():  # written by make_house.py for sizes other than 640 x 480
        lines = [ln for ln in (data / "intrinsics.txt").read_text().splitlines() if ln and not ln.startswith("#")]
        fx_fy_cx_cy = tuple(float(v) for v in lines[0].split(","))
    with open_data(str(data), intrinsics=fx_fy_cx_cy) as loader:
        intr = loader.intrinsics
        for i, frame in enumerate(loader):
            if i % stride:
                continue
            if frames is not None and len(poses) >= frames:
                break
            depth = np.where(frame.depth_m <= DEPTH_MAX_M, frame.depth_m, np.float32(0.0))
            vol.integrate(depth, intr, frame.T_world_cam_gt, color=frame.color)
            poses.append(frame.T_world_cam_gt)
            rows.append((frame.index, vol.memory_bytes, vol.host_memory_bytes, budget or 0))
    fuse_s = time.perf_counter() - start
    with open(out / "memory.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "device_bytes", "host_bytes", "budget_bytes"])
        w.writerows(rows)
    start = time.perf_counter()
    vertices, triangles = vol.export_mesh(out / "mesh.ply")
    mesh_s = time.perf_counter() - start
    s = vol.summary()
    return {"data": str(data), "voxel_size_m": voxel_m, "truncation_m": vol.truncation_m, "depth_max_m": DEPTH_MAX_M,
            "budget_bytes": budget, "frames": len(rows), "stride": stride,
            "device_bytes_peak_sampled": max(r[1] for r in rows), "map_device_bytes_peak": s["map_device_bytes_peak"],
            "host_bytes_end": rows[-1][2], "host_bytes_peak": max(r[2] for r in rows),
            **{k: s[k] for k in ("swap_outs", "swap_ins", "swapped_out_blocks", "dropped_blocks", "swap_conflicts",
                                 "budget_overflow_views", "empty_blocks_released", "allocated_blocks")},
            "fuse_s": fuse_s, "fps": len(rows) / fuse_s, "mesh_s": mesh_s, "mesh_vertices": vertices,
            "mesh_triangles": triangles, "intrinsics": intr, "poses": poses}


def score(out: Path, result: dict, tolerance_m: float, samples: int = 300_000) -> dict:
    import trimesh
    from scipy.spatial import cKDTree

    layout = layout_of_folder(result["data"])
    scene = house_scene(layout)
    mesh = trimesh.load(out / "mesh.ply", process=False)
    v = np.asarray(mesh.vertices)
    rng = np.random.default_rng(0)
    dist = np.abs(scene.sdf(v[rng.choice(len(v), min(len(v), 1_000_000), replace=False)]))
    truth = house_true_mesh(0.02, layout)  # its vertices lie on the surface to micrometres: points to sample
    points = np.asarray(truth.vertices)[rng.choice(len(truth.vertices), min(samples, len(truth.vertices)),
                                                   replace=False)]
    seen = observed(points, result["poses"], result["intrinsics"], scene)
    near = cKDTree(v).query(points[seen], distance_upper_bound=tolerance_m)[0] <= tolerance_m
    return {"median_vertex_distance_mm": 1e3 * float(np.median(dist)),
            "mean_vertex_distance_mm": 1e3 * float(np.mean(dist)),
            "p90_vertex_distance_mm": 1e3 * float(np.percentile(dist, 90)),
            "completeness": float(near.mean()), "tolerance_m": tolerance_m, "surface_samples_observed": int(seen.sum())}


def observed(points: np.ndarray, poses, intr, scene, every: int = 15) -> np.ndarray:
    """Which true-surface points some frame (every `every`-th fused one) saw: inside the image, in
    front within DEPTH_MAX_M, and not occluded (the scene's depth, rendered at a quarter of the
    resolution, reaches them)."""
    from vkfusion.synthetic.render import render

    intr = intr.scaled(2)
    seen = np.zeros(len(points), bool)
    for T in poses[::every]:
        p = (points - T[:3, 3]) @ T[:3, :3]
        z = p[:, 2]
        ok = (z > 0.2) & (z < DEPTH_MAX_M)
        u = np.round(intr.fx * p[:, 0] / np.where(ok, z, 1) + intr.cx).astype(int)
        r = np.round(intr.fy * p[:, 1] / np.where(ok, z, 1) + intr.cy).astype(int)
        ok &= (u >= 0) & (u < intr.width) & (r >= 0) & (r < intr.height)
        depth = render(scene, intr, T).depth_m
        idx = np.flatnonzero(ok)
        ok[idx] = np.abs(depth[r[idx], u[idx]] - z[idx]) < 0.05
        seen |= ok
    return seen


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--voxel", type=float, default=0.01)
    ap.add_argument("--budget-mb", type=float, default=256.0, help="device budget in MiB (0: none; default 256)")
    ap.add_argument("--stride", type=int, default=1)
    ap.add_argument("--frames", type=int, default=None, help="fuse at most N frames (default all)")
    ap.add_argument("--tolerance", type=float, default=None, help="completeness distance (default 2 voxels)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    result = fuse(args.data, args.voxel, args.budget_mb, args.stride, args.frames, args.out)
    result.update(score(args.out, result, args.tolerance or 2 * args.voxel))
    result.pop("poses")
    result.pop("intrinsics")
    (args.out / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
