"""Fast hand-held orbits of a synthetic room, several seeds: does tracking hold at about 1 m/s?

    OPENBLAS_NUM_THREADS=1 python tools/fast_orbits.py [--seeds 1,2,3] [--frames 300]
        [--path orbit|wall|corridor] [--map sparse|dense] [--radius M] [--step-deg D]
        [--width 640 --height 480] [--config FILE] [--light camera] [--exposure FRAME]

Each seed renders `vkfusion.synthetic.trajectory.fast_orbit` (a 2 m circle about a 5 x 5 x 3 m
room's centre at 0.85-1.0 degrees, 3.0-3.8 cm, per frame; start, radius and a bob of eye and
target vary with the seed) with Kinect-like depth noise, 0.5 % of pixels missing at random, pixels
seen beyond 83 degrees from their normal mostly dropped and depth measured to 6 m, fuses it with
FusionConfig defaults but depth up to 5 m (--map as `vkfusion run --map`), and prints per seed:
the step per frame, lost frames, ATE RMSE, the lowest inlier ratio, fps and the fields --config
set. The issue's bar: no lost frame and ATE <= 0.5 cm on every seed.

--config FILE takes FusionConfig fields from a TOML file (as `vkfusion run --config`; --map and
the 5 m depth range still apply), to compare a setting with the defaults on the same orbits.

--light camera lights the colour from the camera (vkfusion.synthetic.lighting.CameraLight: a
point's brightness changes with its distance and the angle it is seen at); --exposure FRAME
steps the exposure at that frame (ExposureChange: gain 0.6, bias 20 over 5 frames). Both make
colour disagree with geometry, where the photometric term must not make tracking worse.

--path wall walks the same room with furniture against its walls (`scene.wall_room_scene`) at
1 m/s on a circle 0.8 m from the walls, facing them (`trajectory.wall_walk`; --radius and
--step-deg do not apply); --path corridor walks down a low-texture 14 m corridor at 1 m/s looking
about (`scene.corridor_scene`, `trajectory.corridor_walk`).
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def run_seed(seed: int, args) -> dict:
    from vkfusion import FusionConfig, KinectFusion
    from vkfusion.eval.metrics import ate
    from vkfusion.synthetic import scene, trajectory
    from vkfusion.synthetic.sequence import fast_motion_sequence

    if args.path == "orbit":
        poses, room = trajectory.fast_orbit(args.frames, seed=seed, radius_m=args.radius, step_deg=args.step_deg), None
    elif args.path == "wall":
        poses, room = trajectory.wall_walk(args.frames, seed=seed), scene.wall_room_scene()
    else:
        poses, room = trajectory.corridor_walk(args.frames, seed=seed), scene.corridor_scene()
    from vkfusion.synthetic.lighting import CameraLight, ExposureChange

    light = CameraLight() if args.light == "camera" else None
    exposure = None if args.exposure is None else ExposureChange(args.exposure)
    seq = fast_motion_sequence(poses, width=args.width, height=args.height, seed=seed, scene=room, light=light,
                               exposure=exposure)
    from vkfusion.config_file import load_config

    fields = load_config(args.config) if args.config else {}
    from_file = sorted(fields)
    fields.update(map=args.map, depth_max_m=5.0, **({"volume_size_m": (5.0, 5.0, 5.0)} if args.map == "dense" else {}))
    config = FusionConfig(**fields)
    fusion = KinectFusion(seq.intrinsics, config)
    results, gt, elapsed = [], [], 0.0
    for frame in seq:
        start = time.perf_counter()
        results.append(fusion.process(frame))
        elapsed += time.perf_counter() - start
        gt.append(frame.T_world_cam_gt)
    t = np.arange(len(results), dtype=float)
    est = np.asarray([r.T_world_cam for r in results])
    step = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    tracked = [r.inlier_ratio for r in results[1:] if r.tracked]
    return {"seed": seed, "frames": len(results), "step_cm": [round(100 * step.min(), 2), round(100 * step.max(), 2)],
            "lost": [r.frame_index for r in results if not r.tracked],
            "ate_cm": round(100 * ate((t, np.asarray(gt)), (t, est))["rmse"], 3),
            "min_inlier_ratio": round(min(tracked), 3) if tracked else None,
            "fps": round(len(results) / elapsed, 2), "config_file_fields": from_file}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--path", choices=("orbit", "wall", "corridor"), default="orbit")
    ap.add_argument("--map", choices=("sparse", "dense"), default="sparse")
    ap.add_argument("--radius", type=float, default=2.0, help="orbit radius in metres before the seed's +-10 %%")
    ap.add_argument("--step-deg", type=float, default=1.0, help="degrees per frame before the seed's 0.85-1.0 x")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--config", default=None, help="FusionConfig fields from a TOML file (default: the defaults)")
    ap.add_argument("--light", choices=("none", "camera"), default="none", help="colour lit from the camera")
    ap.add_argument("--exposure", type=int, default=None, help="an exposure step at this frame")
    args = ap.parse_args()
    reports = [run_seed(int(s), args) for s in args.seeds.split(",")]
    for r in reports:
        print(json.dumps(r), flush=True)
    ok = all(not r["lost"] and r["ate_cm"] <= 0.5 for r in reports)
    print("every seed tracked with ATE <= 0.5 cm" if ok else "some seed lost frames or exceeded 0.5 cm")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
