"""Open3D dense SLAM (open3d.t.pipelines.slam.Model) on an RGB-D sequence, as its dense_slam example runs it.

Settings are those of Open3D's examples/python/t_reconstruction_system (default_config.yml):
voxel 0.0058 m, 16^3 blocks, 40000 blocks, depth_max 3.0 m, depth_min 0.1 m, odometry distance
threshold 0.07 m, truncation 8 voxels, CPU device; depth_scale is the data set's (1000 for 7-Scenes).
Per frame: read the depth PNG (o3d.t.io.read_image, inside the timed loop), track_frame_to_model
(not for frame 0), T_frame_to_model = T_frame_to_model @ transformation, update_frame_pose,
integrate, synthesize_model_frame. The model's voxel grid has a colour channel, so integrate
needs a colour image: a constant mid-grey image made once (7-Scenes colour is not registered to
depth, and decoding it would only add work vkfusion does not do).

Alone:   python tools/bench_open3d.py SEQUENCE [--frames N] [--out DIR]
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
    "device": "CPU:0",
}
COLOR_NOTE = "constant grey colour image (created once, not decoded)"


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


def run_open3d(depth_files, intrinsics, depth_scale: float, settings: dict = DEFAULTS,
               progress: bool = False, mesh_path=None) -> dict:
    """Dense SLAM over `depth_files` (paths of 16-bit depth images, in order).

    intrinsics: (width, height, fx, fy, cx, cy). Returns frames, wall_s (from before the model is
    created to after the last frame, image reading included), fps, poses ((N, 4, 4) list,
    camera-to-world, world = first camera), failed (frames whose tracking raised; they keep the
    previous pose), open3d_version. mesh_path: where to write the model's mesh afterwards (untimed).
    """
    import open3d as o3d
    import open3d.core as o3c

    s = {**DEFAULTS, **settings}
    start = time.perf_counter()
    width, height, fx, fy, cx, cy = intrinsics
    device = o3c.Device(s["device"])
    K = o3c.Tensor(np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]))
    T_frame_to_model = o3c.Tensor(np.identity(4))
    model = o3d.t.pipelines.slam.Model(s["voxel_size"], s["block_resolution"], s["block_count"],
                                       T_frame_to_model, device)
    input_frame = o3d.t.pipelines.slam.Frame(int(height), int(width), K, device)
    raycast_frame = o3d.t.pipelines.slam.Frame(int(height), int(width), K, device)
    color = o3d.t.geometry.Image(o3c.Tensor(np.full((int(height), int(width), 3), 128, np.uint8))).to(device)
    poses, failed = [], []
    for i, path in enumerate(depth_files):
        depth = o3d.t.io.read_image(str(path)).to(device)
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
            print(f"  open3d {i + 1}/{len(depth_files)} {(i + 1) / (time.perf_counter() - start):.2f} fps",
                  file=sys.stderr, flush=True)
    wall = time.perf_counter() - start
    n = len(poses)
    if mesh_path is not None:
        o3d.io.write_triangle_mesh(str(mesh_path), model.voxel_grid.extract_triangle_mesh().to_legacy())
    return {"engine": "open3d", "frames": n, "wall_s": wall, "fps": n / wall if wall > 0 else 0.0,
            "poses": np.asarray(poses).tolist(), "failed": failed, "tracked": n - len(failed),
            "open3d_version": o3d.__version__, "settings": s, "depth_scale": depth_scale, "color": COLOR_NOTE}


def child_main(spec_path: str, result_path: str) -> None:
    """Run as tools/bench.py's subprocess: read the job, run, write the result with peak RSS."""
    spec = json.loads(Path(spec_path).read_text())
    result = run_open3d(spec["depth_files"], spec["intrinsics"], spec["depth_scale"],
                        spec.get("open3d_settings", {}), progress=spec.get("progress", False),
                        mesh_path=spec.get("mesh_path"))
    result["peak_rss_mib"] = peak_rss_mib()
    Path(result_path).write_text(json.dumps(result))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence", nargs="?", help="data folder (any format vkfusion.loaders.open reads)")
    ap.add_argument("--frames", type=int, default=None, help="first N frames (default: all)")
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

    loader, depth_files = open_sequence(args.sequence, args.frames)
    k = loader.intrinsics
    gt, _ = ground_truth(loader)
    result = run_open3d(depth_files, (k.width, k.height, k.fx, k.fy, k.cx, k.cy), loader.depth_scale, progress=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    poses = np.asarray(result["poses"])
    write_tum(out / "open3d_trajectory.txt", np.arange(len(poses)) / 30.0, poses)
    result["peak_rss_mib"] = peak_rss_mib()
    result["ate_rmse_m"] = ate_rmse(gt, poses)
    (out / "open3d.json").write_text(json.dumps({k_: v for k_, v in result.items() if k_ != "poses"}, indent=2))
    ate = result["ate_rmse_m"]
    print(f"Open3D {result['open3d_version']}: {result['frames']} frames, {result['fps']:.2f} fps, "
          f"peak RSS {result['peak_rss_mib']:.0f} MiB, ATE RMSE "
          f"{'n/a' if ate is None else f'{100 * ate:.2f} cm'}, tracking failures {len(result['failed'])}")


if __name__ == "__main__":
    main()
