"""Two builds of vkfusion on the same frames: tools/bench.py's vkfusion run (its --child, the same
timed code: start-up, every frame with decoding, mesh extraction) under this checkout's Python and
under another installation's, alternating which goes first in each round.

    OPENBLAS_NUM_THREADS=1 python tools/bench_builds.py SEQUENCE --before PYTHON [--frames N]
        [--rounds R] [--voxel M] [--out DIR]

PYTHON: the interpreter of the other build (e.g. a venv with an earlier commit installed). Same
settings for both, those of tools/bench.py (voxel --voxel, default 3/512 m; truncation vkfusion's
default at that voxel; depth to FusionConfig's depth_max_m; colour integrated; mesh at bench.py's
weight threshold). Prints each run and the median fps of each build with the ratio.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS))

import bench  # noqa: E402


def main() -> int:
    from vkfusion.config import FusionConfig, default_truncation_m

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence")
    ap.add_argument("--before", required=True, help="the other build's Python interpreter")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--voxel", type=float, default=bench.OPEN3D_VOXEL_M)
    ap.add_argument("--out", type=Path, default=Path("bench-builds-out"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    loader, files, colors = bench.open_sequence(args.sequence, args.frames, color=True)
    k = loader.intrinsics
    config = {"map": "sparse", "voxel_size_m": args.voxel, "truncation_m": default_truncation_m(args.voxel),
              "depth_max_m": FusionConfig().depth_max_m, "color": True}
    spec = {"sequence": args.sequence, "frames": args.frames, "depth_files": files, "color_files": colors,
            "color": True, "depth_scale": loader.depth_scale, "intrinsics": [k.width, k.height, k.fx, k.fy, k.cx, k.cy],
            "progress": False, "vkfusion_config": config, "mesh_path": str(args.out / "mesh.ply"),
            "min_weight": bench.vkfusion_min_weight(bench.WEIGHT_THRESHOLD, FusionConfig().max_weight)}
    spec_path = args.out / "spec.json"
    spec_path.write_text(json.dumps(spec))
    builds = {"after": sys.executable, "before": args.before}
    fps: dict[str, list[float]] = {name: [] for name in builds}
    for r in range(args.rounds):
        for name in (("before", "after") if r % 2 == 0 else ("after", "before")):
            result_path = args.out / f"result_{name}.json"
            result_path.unlink(missing_ok=True)
            cmd = [builds[name], str(TOOLS / "bench.py"), "--child", str(spec_path), str(result_path)]
            subprocess.run(cmd, check=True, env={**__import__("os").environ, "OPENBLAS_NUM_THREADS": "1"})
            res = json.loads(result_path.read_text())
            fps[name].append(res["fps"])
            print(f"round {r + 1} {name}: {res['fps']:.3f} fps whole run, {res['fusion_fps']:.3f} fps frame loop, "
                  f"{res['mesh_s']:.2f} s mesh, map {res['memory']['used_bytes'] / 2**20:.0f} MiB", flush=True)
    b, a = float(np.median(fps["before"])), float(np.median(fps["after"]))
    print(f"median fps: before {b:.3f}, after {a:.3f}, after / before {a / b:.3f} ({len(files)} frames, voxel "
          f"{args.voxel * 1000:.2f} mm)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
