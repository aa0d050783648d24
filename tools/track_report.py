"""Per-frame tracking report: what ICP saw on each frame, and where tracking went wrong.

    OPENBLAS_NUM_THREADS=1 python tools/track_report.py DATA [--frames N] [--map sparse|dense]
        [--voxel M] [--intrinsics fx,fy,cx,cy] [--out DIR]

Fuses DATA (a data set folder or 'synthetic:...') with FusionConfig defaults (--map, --voxel
change them) and prints one line per frame: state, ICP iterations, prediction coverage (share of
the frame's valid depth pixels at the prediction level that the model predicted from the frame's
pose, after it was fused), per pyramid level the inliers / valid live pixels and the RMS
point-to-plane residual of the level's first and last iteration, the error against ground truth
(when the data has it; the estimated trajectory aligned to it) and the reason of a lost frame.
Writes DIR/track_report.json (every figure) and, with ground truth, DIR/track_report.png (error,
inlier ratios, residuals and coverage over the frames, lost frames in red, degenerate ones in orange).
A degenerate frame's line gives the number of directions ICP left at the motion prior ("weak N").
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def level_figures(steps) -> dict[int, dict]:
    """Per pyramid level: inliers, valid live pixels and RMS residual of its first and last step."""
    out: dict[int, dict] = {}
    for s in steps:
        entry = out.setdefault(s.level, {"first": None, "last": None})
        figures = {"inliers": s.inliers, "valid": s.valid_live, "rms_mm": round(1000 * s.rms_residual_m, 3)}
        entry["first"] = entry["first"] or figures
        entry["last"] = figures
    return out


def run(data: str, frames, config, intrinsics) -> tuple[list[dict], bool]:
    from vkfusion import KinectFusion
    from vkfusion.loaders import open as open_data

    options = {} if intrinsics is None else {"intrinsics": intrinsics}
    if frames is not None:
        options["max_frames"] = frames
    rows, has_gt = [], False
    with open_data(data, **options) as loader:
        fusion = KinectFusion(loader.intrinsics, config)
        for frame in loader:
            r = fusion.process(frame)
            has_gt = has_gt or frame.T_world_cam_gt is not None
            coverage = fusion.prediction_coverage()
            rows.append({"index": frame.index, "state": r.state, "reason": r.reason, "iterations": r.icp_iterations,
                         "weak_directions": np.round(r.weak_directions, 4).tolist(),
                         "coverage": None if np.isnan(coverage) else round(coverage, 4),
                         "levels": level_figures(r.icp_steps),
                         "T_world_cam": r.T_world_cam.tolist(),
                         "T_world_cam_gt": None if frame.T_world_cam_gt is None else frame.T_world_cam_gt.tolist()})
    return rows, has_gt


def add_errors(rows: list[dict]) -> float:
    """Adds "error_cm" to each row: the error with ground truth (the estimated trajectory aligned to
    it over those frames), None without; returns the ATE RMSE in cm."""
    from vkfusion.eval.metrics import umeyama_se3

    known = [r for r in rows if r["T_world_cam_gt"] is not None]
    est = np.asarray([r["T_world_cam"] for r in known])[:, :3, 3]
    gt = np.asarray([r["T_world_cam_gt"] for r in known])[:, :3, 3]
    S = umeyama_se3(est, gt)
    err = np.linalg.norm(est @ S[:3, :3].T + S[:3, 3] - gt, axis=1)
    for r in rows:
        r["error_cm"] = None
    for r, e in zip(known, err):
        r["error_cm"] = round(100 * float(e), 3)
    return float(100 * np.sqrt(np.mean(err ** 2)))


def line(row: dict) -> str:
    levels = []
    for level in sorted(row["levels"], reverse=True):
        first, last = row["levels"][level]["first"], row["levels"][level]["last"]
        levels.append(f"L{level} {first['inliers']}/{first['valid']} {first['rms_mm']:.2f}->"
                      f"{last['inliers']}/{last['valid']} {last['rms_mm']:.2f}mm")
    error = f" err {row['error_cm']:.2f}cm" if row.get("error_cm") is not None else ""
    reason = f"  ({row['reason']})" if row["reason"] else ""
    coverage = "  n/a" if row["coverage"] is None else f"{row['coverage']:.3f}"
    weak = f" weak {len(row['weak_directions'])}" if row["weak_directions"] else ""
    return (f"{row['index']:5d} {row['state']:<11}{weak} it {row['iterations']:2d} cov {coverage} "
            f"{'  '.join(levels)}{error}{reason}")


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = np.array([r["index"] for r in rows])
    lost = np.array([r["state"] == "lost" for r in rows])
    degenerate = np.array([r["state"] == "degenerate" for r in rows])
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    axes[0].plot(idx, [np.nan if r["error_cm"] is None else r["error_cm"] for r in rows], color="k")
    axes[0].set_ylabel("error vs ground truth (cm)")
    levels = sorted({lv for r in rows for lv in r["levels"]}, reverse=True)
    for lv in levels:
        last = [r["levels"].get(lv, {}).get("last") for r in rows]
        ratio = [np.nan if f is None or not f["valid"] else f["inliers"] / f["valid"] for f in last]
        rms = [np.nan if f is None else f["rms_mm"] for f in last]
        axes[1].plot(idx, ratio, label=f"level {lv}")
        axes[2].plot(idx, rms, label=f"level {lv}")
    axes[1].set_ylabel("inliers / valid (last iteration)")
    axes[2].set_ylabel("RMS residual (mm)")
    axes[3].plot(idx, [np.nan if r["coverage"] is None else r["coverage"] for r in rows], color="tab:green")
    axes[3].set_ylabel("prediction coverage")
    axes[3].set_xlabel("frame")
    for ax in axes:
        for i in idx[lost]:
            ax.axvspan(i - 0.5, i + 0.5, color="tab:red", alpha=0.2, lw=0)
        for i in idx[degenerate]:
            ax.axvspan(i - 0.5, i + 0.5, color="tab:orange", alpha=0.2, lw=0)
    if levels:
        axes[1].legend(loc="lower left")
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> int:
    from vkfusion.config import FusionConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--map", choices=("sparse", "dense"), default=FusionConfig().map)
    ap.add_argument("--voxel", type=float, default=None, help="voxel edge in metres (default: FusionConfig's)")
    ap.add_argument("--intrinsics", default=None, help="fx,fy,cx,cy (as vkfusion run --intrinsics)")
    ap.add_argument("--out", type=Path, default=Path("track-report"))
    args = ap.parse_args()
    config = FusionConfig(map=args.map, voxel_size_m=args.voxel)
    intr = None if args.intrinsics is None else tuple(float(v) for v in args.intrinsics.split(","))
    rows, has_gt = run(args.data, args.frames, config, intr)
    ate_cm = add_errors(rows) if has_gt else None
    for row in rows:
        print(line(row))
    lost = [r["index"] for r in rows if r["state"] == "lost"]
    summary = {"data": args.data, "frames": len(rows), "lost": len(lost), "lost_frames": lost,
               "relocalised": [r["index"] for r in rows if r["state"] == "relocalised"],
               "degenerate_frames": [r["index"] for r in rows if r["state"] == "degenerate"],
               "ate_cm": None if ate_cm is None else round(ate_cm, 3)}
    print(json.dumps(summary))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "track_report.json").write_text(json.dumps({**summary, "rows": rows}, indent=1))
    if has_gt:
        plot(rows, args.out / "track_report.png", f"{Path(args.data).name}: ATE {ate_cm:.2f} cm, {len(lost)} lost (red), "
             f"{len(summary['degenerate_frames'])} degenerate (orange)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
