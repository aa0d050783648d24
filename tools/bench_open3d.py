"""Open3D dense SLAM (open3d.t.pipelines.slam.Model) on an RGB-D sequence, as its dense_slam example runs it.

Settings are those of Open3D's examples/python/t_reconstruction_system (default_config.yml):
voxel 0.0058 m, 16^3 blocks, 40000 blocks, depth_max 3.0 m, depth_min 0.1 m, odometry distance
threshold 0.07 m, truncation 8 voxels, mesh weight threshold 3.0 (surface_weight_thr, also the
default of VoxelBlockGrid.extract_triangle_mesh), CPU device; depth_scale is the data set's (1000
for 7-Scenes). Per frame, as dense_slam.py: read the depth and the colour image
(o3d.t.io.read_image, inside the timed loop), track_frame_to_model (not for frame 0),
T_frame_to_model = T_frame_to_model @ transformation, update_frame_pose, integrate,
synthesize_model_frame (enable_color False: the model frame is depth only). The model's voxel grid
always holds a colour channel and Model.integrate always reads the frame's "color" image (a frame
without one raises "Input tensor must be 2-D or 3-D"); given a 0x0 colour image it integrates depth
only (VoxelBlockGrid.integrate skips colour for an empty image, with a warning per frame), which is
what `color_files=None` does. Colour from a camera not registered to depth (7-Scenes) is the same
work.

Timing: wall clock from before the model is created to after the mesh is extracted
(model.extract_trianglemesh(weight_threshold)), split into start-up, the frame loop and mesh
extraction; writing the mesh file is not timed. Memory: the voxel block grid's hash map holds
capacity() preallocated blocks (created zero-filled, so resident from the start) of which size()
are active; both, times the bytes of one block's voxels, are reported apart (block_memory).

Alone:   python tools/bench_open3d.py SEQUENCE [--frames N] [--depth-only] [--out DIR]
  prints fps, peak RSS and ATE RMSE and writes DIR/open3d_trajectory.txt (TUM, camera-to-world,
  world = first camera) and DIR/open3d.json.
From tools/bench.py:   python tools/bench_open3d.py --spec SPEC.json --result RESULT.json
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

# Open3D's dense_slam defaults (examples/python/t_reconstruction_system/default_config.yml).
DEFAULTS = {
    "voxel_size": 0.0058,
    "block_resolution": 16,
    "block_count": 40000,
    "depth_max": 3.0,
    "depth_min": 0.1,
    "odometry_distance_thr": 0.07,
    "trunc_voxel_multiplier": 8.0,
    "surface_weight_thr": 3.0,
    "device": "CPU:0",
}
COLOR_FROM_DATA = "the data's colour images, decoded in the timed loop"
COLOR_NONE = "none (0x0 colour image: depth-only integration)"


def peak_rss_mib(status_text: str | None = None) -> float:
    """Peak resident set size of this process in MiB: VmHWM of /proc/self/status (ru_maxrss would
    also count the parent's memory at the fork before exec, which Linux keeps in it); ru_maxrss
    where there is no /proc."""
    from memory_soak import status_bytes

    try:
        text = Path("/proc/self/status").read_text() if status_text is None else status_text
        return status_bytes(text, "VmHWM") / 2**20
    except (OSError, ValueError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def block_bytes(voxels_per_block: int, bytes_per_voxel: Sequence[int]) -> int:
    """Bytes of one block's voxel data: voxels_per_block times the sum of the attributes' bytes per
    voxel (Open3D's slam model: tsdf float32 4 + weight uint16 2 + colour 3 x uint16 6 = 12)."""
    if voxels_per_block <= 0 or any(b < 0 for b in bytes_per_voxel):
        raise ValueError(f"need voxels_per_block > 0 and bytes >= 0, got {voxels_per_block}, {bytes_per_voxel}")
    return int(voxels_per_block) * int(sum(bytes_per_voxel))


def block_memory(blocks_used: Optional[int], blocks_capacity: Optional[int], bytes_per_block: Optional[int],
                 held_bytes: Optional[int] = None, voxels_per_block: Optional[int] = None) -> dict:
    """A map's memory, use and capacity apart: blocks_used (allocated / active) and blocks_capacity
    (the pool it holds now) of bytes_per_block each -> used_bytes, capacity_bytes, and held_bytes
    (every buffer of the map where the engine reports it, else capacity_bytes). A map without blocks
    (a dense box: all of it is the map) gives blocks None and used = capacity = held."""
    if blocks_used is None:
        if held_bytes is None:
            raise ValueError("a map without blocks needs held_bytes")
        return {"blocks_used": None, "blocks_capacity": None, "block_bytes": None, "voxels_per_block": None,
                "used_bytes": int(held_bytes), "capacity_bytes": int(held_bytes), "held_bytes": int(held_bytes)}
    if blocks_capacity is None or bytes_per_block is None or not 0 <= blocks_used <= blocks_capacity:
        raise ValueError(f"need 0 <= blocks_used <= blocks_capacity, got {blocks_used}, {blocks_capacity}")
    capacity = int(blocks_capacity) * int(bytes_per_block)
    return {"blocks_used": int(blocks_used), "blocks_capacity": int(blocks_capacity),
            "block_bytes": int(bytes_per_block), "voxels_per_block": voxels_per_block,
            "used_bytes": int(blocks_used) * int(bytes_per_block), "capacity_bytes": capacity,
            "held_bytes": capacity if held_bytes is None else int(held_bytes)}


def open3d_memory(voxel_grid) -> dict:
    """block_memory of an Open3D VoxelBlockGrid: hashmap().size() active blocks of
    hashmap().capacity(), each block_resolution^3 voxels of the grid's attributes (tsdf, weight,
    colour); held = the value buffers plus the keys (3 x int32 per block) of the whole capacity."""
    hashmap = voxel_grid.hashmap()
    attrs = [voxel_grid.attribute(name) for name in ("tsdf", "weight", "color")]
    shape = list(attrs[0].shape)
    voxels = int(np.prod(shape[1:4]))
    per_voxel = [int(np.prod(list(a.shape)[4:])) * a.dtype.byte_size() for a in attrs]
    bpb = block_bytes(voxels, per_voxel)
    capacity = int(hashmap.capacity())
    key = hashmap.key_tensor()
    key_bytes = int(np.prod(list(key.shape)[1:])) * key.dtype.byte_size()
    return block_memory(int(hashmap.size()), capacity, bpb, capacity * (bpb + key_bytes), voxels)


def run_open3d(depth_files, intrinsics, depth_scale: float, settings: dict = DEFAULTS,
               progress: bool = False, mesh_path=None, color_files=None) -> dict:
    """Dense SLAM over `depth_files` (paths of 16-bit depth images, in order) and `color_files`
    (their colour images, same size; None: integrate depth only through a 0x0 colour image).

    intrinsics: (width, height, fx, fy, cx, cy). Returns frames, wall_s (from before the model is
    created to after the mesh is extracted, image reading included) with its parts startup_s,
    fusion_s (the frame loop) and mesh_s, fps (frames / wall_s), fusion_fps (frames / fusion_s),
    poses ((N, 4, 4) list, camera-to-world, world = first camera), failed (frames whose tracking
    raised; they keep the previous pose), memory (open3d_memory after the last frame),
    mesh_vertices, weight_threshold, open3d_version. mesh_path: where to write the mesh (untimed).
    """
    import open3d as o3d
    import open3d.core as o3c

    s = {**DEFAULTS, **settings}
    if color_files is not None and len(color_files) != len(depth_files):
        raise ValueError(f"{len(color_files)} colour images for {len(depth_files)} depth images")
    if color_files is None:  # VoxelBlockGrid.integrate warns once per frame about the 0x0 image
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    start = time.perf_counter()
    width, height, fx, fy, cx, cy = intrinsics
    device = o3c.Device(s["device"])
    K = o3c.Tensor(np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]))
    T_frame_to_model = o3c.Tensor(np.identity(4))
    model = o3d.t.pipelines.slam.Model(s["voxel_size"], s["block_resolution"], s["block_count"],
                                       T_frame_to_model, device)
    input_frame = o3d.t.pipelines.slam.Frame(int(height), int(width), K, device)
    raycast_frame = o3d.t.pipelines.slam.Frame(int(height), int(width), K, device)
    no_color = o3d.t.geometry.Image(o3c.Tensor(np.zeros((0, 0, 3), np.uint8))).to(device)
    started = time.perf_counter()
    poses, failed = [], []
    for i, path in enumerate(depth_files):
        depth = o3d.t.io.read_image(str(path)).to(device)
        color = no_color if color_files is None else o3d.t.io.read_image(str(color_files[i])).to(device)
        input_frame.set_data_from_image("depth", depth)
        input_frame.set_data_from_image("color", color)
        if i > 0:
            try:
                result = model.track_frame_to_model(input_frame, raycast_frame, depth_scale, s["depth_max"],
                                                    s["odometry_distance_thr"])
                T_frame_to_model = T_frame_to_model @ result.transformation
            except RuntimeError as e:  # Open3D raises when odometry finds too few correspondences
                failed.append((i, str(e).strip()))
        poses.append(T_frame_to_model.cpu().numpy())
        model.update_frame_pose(i, T_frame_to_model)
        model.integrate(input_frame, depth_scale, s["depth_max"], s["trunc_voxel_multiplier"])
        model.synthesize_model_frame(raycast_frame, depth_scale, s["depth_min"], s["depth_max"],
                                     s["trunc_voxel_multiplier"], False)
        if progress and (i + 1) % 50 == 0:
            print(f"  open3d {i + 1}/{len(depth_files)} {(i + 1) / (time.perf_counter() - started):.2f} fps",
                  file=sys.stderr, flush=True)
    fused = time.perf_counter()
    mesh = model.extract_trianglemesh(float(s["surface_weight_thr"]))
    done = time.perf_counter()
    memory = open3d_memory(model.voxel_grid)
    vertices = int(mesh.vertex.positions.shape[0]) if "positions" in mesh.vertex else 0
    if mesh_path is not None:
        o3d.io.write_triangle_mesh(str(mesh_path), mesh.to_legacy())
    n = len(poses)
    wall, loop = done - start, fused - started
    return {"engine": "open3d", "frames": n, "wall_s": wall, "startup_s": started - start, "fusion_s": loop,
            "mesh_s": done - fused, "fps": n / wall if wall > 0 else 0.0,
            "fusion_fps": n / loop if loop > 0 else 0.0, "poses": np.asarray(poses).tolist(), "failed": failed,
            "tracked": n - len(failed), "memory": memory, "mesh_vertices": vertices,
            "weight_threshold": float(s["surface_weight_thr"]), "open3d_version": o3d.__version__, "settings": s,
            "depth_scale": depth_scale, "color": COLOR_NONE if color_files is None else COLOR_FROM_DATA}


def child_main(spec_path: str, result_path: str) -> None:
    """Run as tools/bench.py's subprocess: read the job, run, write the result with peak RSS."""
    spec = json.loads(Path(spec_path).read_text())
    result = run_open3d(spec["depth_files"], spec["intrinsics"], spec["depth_scale"],
                        spec.get("open3d_settings", {}), progress=spec.get("progress", False),
                        mesh_path=spec.get("mesh_path"), color_files=spec.get("color_files"))
    result["peak_rss_mib"] = peak_rss_mib()
    Path(result_path).write_text(json.dumps(result))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence", nargs="?", help="data folder (any format vkfusion.loaders.open reads)")
    ap.add_argument("--frames", type=int, default=None, help="first N frames (default: all)")
    ap.add_argument("--depth-only", action="store_true", help="integrate no colour (a 0x0 colour image)")
    ap.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    ap.add_argument("--spec", help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.spec:
        child_main(args.spec, args.result)
        return
    if not args.sequence:
        ap.error("SEQUENCE is required")
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench import open_sequence, ground_truth, ate_rmse
    from vkfusion.io.trajectory import write_tum

    loader, depth_files, color_files = open_sequence(args.sequence, args.frames, color=not args.depth_only)
    k = loader.intrinsics
    gt, _ = ground_truth(open_sequence(args.sequence, args.frames, color=False)[0])
    result = run_open3d(depth_files, (k.width, k.height, k.fx, k.fy, k.cx, k.cy), loader.depth_scale, progress=True,
                        color_files=color_files)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    poses = np.asarray(result["poses"])
    write_tum(out / "open3d_trajectory.txt", np.arange(len(poses)) / 30.0, poses)
    result["peak_rss_mib"] = peak_rss_mib()
    result["ate_rmse_m"] = ate_rmse(gt, poses)
    (out / "open3d.json").write_text(json.dumps({k_: v for k_, v in result.items() if k_ != "poses"}, indent=2))
    ate = result["ate_rmse_m"]
    mem = result["memory"]
    print(f"Open3D {result['open3d_version']}: {result['frames']} frames, {result['fps']:.2f} fps "
          f"(start-up, frames and mesh; frames alone {result['fusion_fps']:.2f} fps), colour: {result['color']}, "
          f"peak RSS {result['peak_rss_mib']:.0f} MiB, blocks {mem['blocks_used']} of {mem['blocks_capacity']} "
          f"({mem['used_bytes'] / 2**20:.0f} of {mem['capacity_bytes'] / 2**20:.0f} MiB), ATE RMSE "
          f"{'n/a' if ate is None else f'{100 * ate:.2f} cm'}, tracking failures {len(result['failed'])}")


if __name__ == "__main__":
    main()
