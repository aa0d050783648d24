"""Use vkfusion as a new user would and check the result: `vkfusion run` with defaults on a data
set, then whether anything was cut off, and a picture of the fused model.

    OPENBLAS_NUM_THREADS=1 python tools/check_run.py DATA [DATA ...] [--out DIR] [--intrinsics fx,fy,cx,cy]

For each DATA: fuses it exactly as `vkfusion run DATA --out DIR/<name>` does (FusionConfig
defaults; --intrinsics as the CLI flag), then back-projects every valid depth pixel (within the
depth range) of the first and the last frame with the estimated pose and reports the share that
lies within 2 voxels of the output mesh ("nothing cut off": >= 95 %), writes DIR/<name>/picture.png
(the fused map rendered from above and behind the first camera, looking at the map's centre) and
prints the summary figures a user reads: frames, lost, fps, ATE, map, memory, warnings. Beside the
2-voxel share it reports the same share for depth up to 2.5 m and the share within 10 cm: a point
beyond 2.5 m from a Kinect-like sensor may lie 2 cm off the fused surface by its own noise and
depth quantisation (about 2.6 cm steps at 3 m for Kinect v1) or by drift between visits of the
same surface, whereas a point whose surface the map cut off has no mesh within 10 cm.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

CLOSE_M = 2.5  # depth up to which a structured-light sensor's noise stays well below 2 voxels of 1 cm


def picture(fusion, path: Path) -> None:
    """The fused map seen from 1 m above and 1.5 m behind the first camera, looking at its centre."""
    from PIL import Image

    bounds = fusion.volume.bounds_m()
    if bounds is None:
        return
    centre = (bounds[0] + bounds[1]) / 2
    eye = np.array([0.0, -1.0, -1.5])  # the first camera's frame: y down, z forward
    image, _ = fusion.volume.render(eye, centre, up=(0.0, -1.0, 0.0), fov_y_deg=70.0, width=800, height=600,
                                    near_m=0.05, far_m=30.0, mode="shaded")
    Image.fromarray(image).save(path)


def check(data: str, out: Path, intrinsics) -> dict:
    import trimesh

    from vkfusion.config import FusionConfig
    from vkfusion.eval.mesh_coverage import fraction_near_mesh, frame_points
    from vkfusion.io.trajectory import read_trajectory
    from vkfusion.loaders import open as open_data
    from vkfusion.run import run_sequence

    options = {} if intrinsics is None else {"intrinsics": intrinsics}
    config = FusionConfig()
    with open_data(data, **options) as loader:
        result = run_sequence(loader, config, out, keep_fusion=True)
    first = last = None
    with open_data(data, **options) as loader:
        for frame in loader:
            first = frame if first is None else first
            last = frame
    _, poses = read_trajectory(result.trajectory_path)
    mesh = trimesh.load(result.mesh_path, force="mesh")
    tolerance = 2 * config.voxel_size_m
    near, near_close, within_10cm = {}, {}, {}
    for name, frame, i in (("first", first, 0), ("last", last, -1)):
        pts = frame_points(frame.depth_m, loader.intrinsics, poses[i], config.depth_min_m, config.depth_max_m)
        close = frame_points(frame.depth_m, loader.intrinsics, poses[i], config.depth_min_m,
                             min(config.depth_max_m, CLOSE_M))
        near[name] = fraction_near_mesh(pts, mesh, tolerance)
        near_close[name] = fraction_near_mesh(close, mesh, tolerance)
        within_10cm[name] = fraction_near_mesh(pts, mesh, 0.1)
    picture(result.fusion, out / "picture.png")
    s = result.summary
    return {"data": data, "frames": s["frames"], "lost": s["lost"], "fps": round(s["fps"], 2),
            "ate_cm": None if s.get("ate_rmse_m") is None else round(100 * s["ate_rmse_m"], 2),
            "map": s["map"], "voxel_size_m": s["voxel_size_m"], "allocated_blocks": s.get("allocated_blocks"),
            "map_memory_mib": round(s["map_memory_bytes"] / 2**20, 1), "mesh_vertices": len(mesh.vertices),
            "near_mesh_first": round(near["first"], 4), "near_mesh_last": round(near["last"], 4),
            "nothing_cut_off": min(near.values()) >= 0.95,
            f"near_mesh_within_{CLOSE_M:g}m": [round(near_close["first"], 4), round(near_close["last"], 4)],
            "within_10cm": [round(within_10cm["first"], 4), round(within_10cm["last"], 4)], "warnings": s.get("warnings", [])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="+")
    ap.add_argument("--out", default="check-out", type=Path)
    ap.add_argument("--intrinsics", default=None, help="fx,fy,cx,cy (as vkfusion run --intrinsics)")
    args = ap.parse_args()
    intr = None if args.intrinsics is None else tuple(float(v) for v in args.intrinsics.split(","))
    reports = []
    for data in args.data:
        name = Path(data).name
        report = check(data, args.out / name, intr)
        reports.append(report)
        print(json.dumps(report), flush=True)
    (args.out / "check.json").write_text(json.dumps(reports, indent=2))
    return 0 if all(r["nothing_cut_off"] for r in reports) else 1


if __name__ == "__main__":
    sys.exit(main())
