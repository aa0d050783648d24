"""Frame-to-model vs frame-to-frame tracking drift against ground truth (the paper's comparison).

    OPENBLAS_NUM_THREADS=1 python tools/drift_plot.py ../shared/data/7scenes-redkitchen \
        [--frames N] [--voxel M] [--out drift.png]

Runs KinectFusion twice on the sequence (tracking="model", then "frame"), with FusionConfig
defaults (the sparse map; --voxel sets its voxel edge), and plots, per frame,
the translational error after SE(3) alignment of each trajectory to the ground truth. Prints the
ATE RMSE of both and writes the PNG (and a JSON of the per-frame errors beside it).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def aligned_errors(gt: np.ndarray, est: np.ndarray) -> np.ndarray:
    """(N,) metres: |S est_t - gt_t| with S the SE(3) Umeyama alignment of est to gt positions."""
    from vkfusion.eval.metrics import umeyama_se3

    S = umeyama_se3(est[:, :3, 3], gt[:, :3, 3])
    moved = est[:, :3, 3] @ S[:3, :3].T + S[:3, 3]
    return np.linalg.norm(moved - gt[:, :3, 3], axis=1)


def track(sequence: str, frames, config) -> tuple[np.ndarray, np.ndarray]:
    from vkfusion import KinectFusion
    from vkfusion.loaders import open as open_data

    options = {"max_frames": frames} if frames else {}
    with open_data(sequence, **options) as loader:
        fusion = KinectFusion(loader.intrinsics, config)
        gt, est = [], []
        for frame in loader:
            est.append(fusion.process(frame).T_world_cam)
            gt.append(frame.T_world_cam_gt)
    return np.asarray(gt), np.asarray(est)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--voxel", type=float, default=None, help="voxel edge in metres (default FusionConfig's)")
    ap.add_argument("--out", type=Path, default=Path("drift.png"))
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vkfusion.config import FusionConfig

    config = FusionConfig() if args.voxel is None else FusionConfig(voxel_size_m=args.voxel)
    errors = {}
    for mode in ("model", "frame"):
        gt, est = track(args.sequence, args.frames, config.with_(tracking=mode))
        errors[mode] = aligned_errors(gt, est)
        print(f"frame-to-{mode}: ATE RMSE {100 * np.sqrt(np.mean(errors[mode] ** 2)):.2f} cm")
    fig, ax = plt.subplots(figsize=(8, 4))
    for mode, label in (("model", "frame-to-model (KinectFusion)"), ("frame", "frame-to-frame")):
        ax.plot(100 * errors[mode], label=f"{label}: RMSE {100 * np.sqrt(np.mean(errors[mode] ** 2)):.2f} cm")
    ax.set_xlabel("frame")
    ax.set_ylabel("aligned position error (cm)")
    ax.set_title(Path(args.sequence).name)
    ax.legend()
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    args.out.with_suffix(".json").write_text(json.dumps({m: e.tolist() for m, e in errors.items()}))
    print(f"plot: {args.out}")


if __name__ == "__main__":
    main()
