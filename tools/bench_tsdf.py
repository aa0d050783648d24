"""Mapping benchmark: surface measurement, integrate, raycast, marching cubes GPU ms at 640x480.

Integrates the frames of vkfusion.synthetic.SyntheticSequence (room scene, true poses, scene
coordinates) into cubic volumes centred on the room (256^3 / 512^3, 3 m / 5 m sides) and raycasts
from the last pose. Prints GPU stage milliseconds (timestamps): surface measurement (bilateral
filter + 3-level pyramid + vertex/normal maps) minimum over the frames, integrate median and
minimum over the frames after the first few, raycast minimum over repeats (full rays at 640x480,
and the tracking prediction: FusionConfig's automatic prediction level, 160x120, hinted by that
level of the filtered depth pyramid), marching cubes of the fused volume (sum of its stages).

    OPENBLAS_NUM_THREADS=1 python tools/bench_tsdf.py [--frames 30] [--repeats 5]
"""
from __future__ import annotations

import argparse

import numpy as np

from vkfusion import TSDFVolume
from vkfusion.config import FusionConfig
from vkfusion.marching_cubes import last_stage_ms
from vkfusion.surface_measurement import SurfaceMeasurement
from vkfusion.synthetic import SyntheticSequence


def truncation_for(voxel_m: float) -> float:
    """4 voxels, at least 3 cm (depth noise of a Kinect-class sensor at 2-3 m)."""
    return max(4.0 * voxel_m, 0.03)


def prediction_inputs(frames, intr):
    """(intrinsics, hint depth) of the tracking prediction for the last frame: the automatic
    prediction level of FusionConfig and that level of the surface-measurement pyramid."""
    level = FusionConfig().effective_prediction_level(intr.width)
    sm = SurfaceMeasurement(intr, levels=level + 1)
    return intr.scaled(level), sm.measure(frames[-1][0])[level]["depth_m"]


def bench(frames, intr, bounds, resolution: int, side_m: float, repeats: int, warmup: int):
    centre = bounds.mean(axis=0)
    voxel = side_m / resolution
    origin = tuple(centre - 0.5 * side_m)
    vol = TSDFVolume(resolution, voxel, origin, truncation_m=truncation_for(voxel), max_weight=64.0)
    integrate_ms = []
    for depth, T in frames:
        vol.integrate(depth, intr, T)
        integrate_ms.append(sum(v for k, v in vol.last_stage_ms.items()))
    steady = integrate_ms[min(warmup, len(integrate_ms) - 1):]
    raycast_ms, hinted_ms = [], []
    hits = 0.0
    pred_intr, hint = prediction_inputs(frames, intr)
    for _ in range(repeats):
        _, _, d = vol.raycast(intr, frames[-1][1], 0.1, 10.0)
        raycast_ms.append(vol.last_stage_ms["raycast"])
        hits = float((d > 0).mean())
        vol.raycast(pred_intr, frames[-1][1], 0.1, 10.0, depth_hint_m=hint, hint_window_m=1.5 * vol.truncation_m)
        hinted_ms.append(vol.last_stage_ms["raycast"])
    vol.extract_mesh()
    mc_ms = sum(last_stage_ms().values())
    return np.median(steady), np.min(steady), np.min(raycast_ms), np.min(hinted_ms), hits, mc_ms


def surface_measurement_ms(frames, intr) -> float:
    """Minimum GPU ms of the whole surface-measurement stage over the frames."""
    sm = SurfaceMeasurement(intr)
    times = []
    for depth, _ in frames:
        sm.measure(depth)
        times.append(sum(sm.last_stage_ms.values()))
    return float(np.min(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=3, help="frames left out of the integrate statistics")
    ap.add_argument("--sizes", default="256,512")
    ap.add_argument("--sides", default="3,5")
    args = ap.parse_args()
    seq = SyntheticSequence(n_frames=args.frames, width=640, height=480)
    frames = [seq.frame(i)[0:3:2] for i in range(args.frames)]
    bounds = seq.scene.bounds_m
    print(f"{args.frames} frames 640x480, room {bounds[0]} .. {bounds[1]}")
    print(f"surface measurement (bilateral + pyramid + maps): {surface_measurement_ms(frames, seq.intrinsics):.1f} ms")
    print(f"{'volume':>12} {'integrate med':>14} {'integrate min':>14} {'raycast min':>12} {'predict min':>11} "
          f"{'hits':>6} {'mesh':>10}")
    for res in (int(s) for s in args.sizes.split(",")):
        for side in (float(s) for s in args.sides.split(",")):
            med, mn, rc, hinted, hits, mc = bench(frames, seq.intrinsics, bounds, res, side, args.repeats,
                                                  args.warmup)
            print(f"{res:>4}^3 {side:>4.1f} m {med:>11.1f} ms {mn:>11.1f} ms {rc:>9.1f} ms {hinted:>8.1f} ms "
                  f"{hits:>6.3f} {mc:>7.1f} ms", flush=True)


if __name__ == "__main__":
    main()
