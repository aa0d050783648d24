"""Score a `vkfusion run` of a synthetic house walk (tools/make_house.py) against its truth.

    python tools/house_eval.py HOUSE_DIR RUN_DIR [--true-poses RUN_DIR] [--mesh-samples 200000] [--json FILE]

Prints, from RUN_DIR's trajectory.txt and summary.json against HOUSE_DIR's groundtruth.txt:
- ATE (SE(3)-aligned RMSE) and every frame's error two ways: aligned as ATE aligns, and anchored at
  the first frame (the run's world is its first camera, so that is the error a user of the map
  sees); how many frames are more than 10 cm off each way, and how many of those summary.json did
  not report (neither degenerate nor lost);
- the error at every 100th frame, the loops closed;
- mesh accuracy: the median and 90th percentile distance of mesh.ply's vertices (a random sample)
  from the house's true surface (`house_scene(layout).distance_to_surface`, exact; the layout is
  the one HOUSE_DIR's house.json names, the ring without one), the mesh brought into
  the scene frame by the first frame (anchored) and by the trajectory's ATE alignment (aligned);
  with --true-poses (a run of the same walk with `--poses gt`) the same for that mesh, and the ratios.
Ground truth only scores here; nothing of it reaches the run.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

OFF_M = 0.10  # the issue's bar: no frame this far off unreported


def frame_errors(house: Path, run: Path) -> dict:
    """ATE, per-frame aligned and anchored errors (m) and frame numbers of a run."""
    from vkfusion.eval.metrics import matched, umeyama_se3

    t, p_gt, p_est = matched(house / "groundtruth.txt", run / "trajectory.txt")
    x_gt, x_est = p_gt[:, :3, 3], p_est[:, :3, 3]
    A = umeyama_se3(x_est, x_gt)  # as vkfusion.eval.metrics.ate aligns
    aligned_m = np.linalg.norm(x_gt - (x_est @ A[:3, :3].T + A[:3, 3]), axis=1)
    G = p_gt[0] @ np.linalg.inv(p_est[0])
    x_anchored = x_est @ G[:3, :3].T + G[:3, 3]
    return {"ate_m": float(np.sqrt(np.mean(aligned_m ** 2))), "frame": np.rint(t * 30.0).astype(int),
            "aligned_m": aligned_m,
            "anchored_m": np.linalg.norm(p_gt[:, :3, 3] - x_anchored, axis=1)}


def mesh_accuracy(house: Path, run: Path, samples: int, seed: int = 0) -> dict:
    """Median and 90th percentile distance (m) of a sample of the run's mesh vertices from the
    house's true surface, the mesh brought into the scene frame two ways: by the first frame (its
    true pose and the run's pose of it: the map as the run left it) and by the trajectory's ATE
    alignment (as ATE scores poses)."""
    import trimesh

    from vkfusion.eval.metrics import matched, umeyama_se3
    from vkfusion.synthetic.house import house_scene, layout_of_folder

    mesh = trimesh.load(run / "mesh.ply", process=False)
    v = np.asarray(mesh.vertices, np.float64)
    v = v[np.random.default_rng(seed).choice(len(v), min(samples, len(v)), replace=False)]
    _, p_gt, p_est = matched(house / "groundtruth.txt", run / "trajectory.txt")
    out, scene = {"vertices": len(mesh.vertices)}, house_scene(layout_of_folder(house))
    for name, G in (("anchored", p_gt[0] @ np.linalg.inv(p_est[0])),
                    ("aligned", umeyama_se3(p_est[:, :3, 3], p_gt[:, :3, 3]))):
        d = scene.distance_to_surface(v @ G[:3, :3].T + G[:3, 3])
        out[name] = {"median_m": float(np.median(d)), "p90_m": float(np.percentile(d, 90))}
    return out


def report(house: Path, run: Path, true_poses: Path | None, samples: int) -> dict:
    e = frame_errors(house, run)
    summary = json.loads((run / "summary.json").read_text())
    reported = {d["index"] for d in summary["degenerate_frames"]} | {d["index"] for d in summary["lost_frames"]}
    out = {"run": str(run), "ate_m": e["ate_m"], "frames": len(e["frame"]), "lost": summary["lost"],
           "degenerate": summary["degenerate"], "loops_closed": summary["loops_closed"]}
    for name in ("aligned", "anchored"):
        err = e[f"{name}_m"]
        off = e["frame"][err > OFF_M]
        out[name] = {"max_m": float(err.max()), "max_at_frame": int(e["frame"][err.argmax()]),
                     "frames_off": int(len(off)), "unreported": int(sum(f not in reported for f in off)),
                     "every_100": {int(f): round(float(x), 4) for f, x in zip(e["frame"], err) if f % 100 == 0}}
    out["mesh"] = mesh_accuracy(house, run, samples)
    if true_poses is not None:
        out["true_pose_mesh"] = mesh_accuracy(house, true_poses, samples)
        out["mesh_ratio"] = {k: out["mesh"][k]["median_m"] / out["true_pose_mesh"][k]["median_m"]
                             for k in ("anchored", "aligned")}
    return out


def print_report(r: dict) -> None:
    print(f"{r['run']}: ATE {100 * r['ate_m']:.2f} cm over {r['frames']} frames, {r['lost']} lost, "
          f"{r['degenerate']} degenerate, {len(r['loops_closed'])} loops closed")
    for loop in r["loops_closed"]:
        print(f"  loop at frame {loop['frame_index']} to keyframe {loop['matched_keyframe']}: "
              f"{100 * loop['correction_m']:.1f} cm, {loop['correction_deg']:.2f} deg, "
              f"{loop['refused_frames']} frames re-fused in {loop['refuse_ms'] / 1000:.0f} s")
    for name in ("aligned", "anchored"):
        a = r[name]
        print(f"  {name}: max {100 * a['max_m']:.1f} cm at frame {a['max_at_frame']}; "
              f"{a['frames_off']} frames > {100 * OFF_M:.0f} cm, {a['unreported']} of them unreported")
        print("    " + " ".join(f"{f}:{100 * x:.1f}" for f, x in a["every_100"].items()))
    for key, label in (("mesh", "mesh"), ("true_pose_mesh", "true-pose mesh")):
        if key in r:
            m = r[key]
            print(f"  {label}: {m['vertices']} vertices; from the true surface: " + ", ".join(
                f"{k} median {1000 * m[k]['median_m']:.1f} mm, p90 {1000 * m[k]['p90_m']:.1f} mm"
                for k in ("anchored", "aligned")))
    if "mesh_ratio" in r:
        print("  mesh median / true-pose mesh median: " + ", ".join(f"{k} {v:.2f}" for k, v in r["mesh_ratio"].items()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("house", type=Path, help="the house folder (make_house.py --out)")
    ap.add_argument("run", type=Path, help="the run's --out folder")
    ap.add_argument("--true-poses", type=Path, default=None, help="a run of the same walk with --poses gt")
    ap.add_argument("--mesh-samples", type=int, default=200_000, help="mesh vertices scored (default 200000)")
    ap.add_argument("--json", type=Path, default=None, help="also write the report here")
    args = ap.parse_args(argv)
    r = report(args.house, args.run, args.true_poses, args.mesh_samples)
    print_report(r)
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
