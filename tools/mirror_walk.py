"""Mirror a house walk left to right, to tell a tracker's one-sided bias from the data's drift.

    python tools/mirror_walk.py write HOUSE_DIR OUT_DIR [--frames N]
    python tools/mirror_walk.py compare HOUSE_DIR RUN_DIR MIRROR_DIR MIRROR_RUN_DIR [--step 150]

`write` copies HOUSE_DIR's first N frames (a tools/make_house.py folder: TUM layout, intrinsics.txt)
with depth and colour flipped along the image columns, cx replaced by W - 1 - cx and every true pose
T replaced by S T S, S = diag(-1, 1, 1, 1): the scene and the camera mirrored in their x axes. A
tracker that treats left and right alike tracks the mirrored walk as the mirror image of the walk,
so its yaw error (about the scene's z, up) changes sign and keeps its size.

`compare` prints, every STEP frames, each run's rotation error about z (degrees; the run anchored
at its first frame, error R_est R_true^T as a rotation vector) and position error (cm). Half the sum
of the two yaw errors is what does not mirror: a bias of the tracker the same way in every camera;
half the difference is the drift the data gave. Run both with loop closure off
(`[loop_closure] enabled = false`), otherwise the corrected trajectories are compared. Ground truth
only scores: nothing of it reaches either run.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0])


def _listed(folder: Path, sub: str) -> List[str]:
    return [line for line in (folder / f"{sub}.txt").read_text().splitlines() if line and not line.startswith("#")]


def write(house: Path, out: Path, frames: Optional[int]) -> Tuple[float, float, float, float]:
    """Write the mirrored walk into `out`; returns its intrinsics (fx, fy, cx, cy)."""
    from PIL import Image

    from vkfusion.io.trajectory import read_trajectory, write_tum

    width = None
    for sub in ("rgb", "depth"):
        (out / sub).mkdir(parents=True, exist_ok=True)
        lines = _listed(house, sub)[:frames]
        for line in lines:
            name = line.split()[1]
            image = np.asarray(Image.open(house / name))
            width = image.shape[1]
            Image.fromarray(np.ascontiguousarray(image[:, ::-1])).save(out / name)
        (out / f"{sub}.txt").write_text(f"# {sub} images of {house}, mirrored left to right\n"
                                        "# timestamp filename\n" + "\n".join(lines) + "\n")
    t, poses = read_trajectory(house / "groundtruth.txt")
    write_tum(out / "groundtruth.txt", t[:frames], np.array([MIRROR @ p @ MIRROR for p in poses[:frames]]))
    fx, fy, cx, cy = (float(v) for v in _listed(house, "intrinsics")[0].split(","))
    mirrored = (fx, fy, width - 1 - cx, cy)
    (out / "intrinsics.txt").write_text(f"# fx,fy,cx,cy for the mirrored walk (vkfusion run --intrinsics)\n"
                                        f"{','.join(f'{v:g}' for v in mirrored)}\n")
    return mirrored


def anchored_errors(house: Path, run: Path) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frame numbers, rotation error about z (degrees) and position error (m), anchored at frame 0."""
    from scipy.spatial.transform import Rotation

    from vkfusion.eval.metrics import matched

    t, p_true, p_est = matched(house / "groundtruth.txt", run / "trajectory.txt")
    p_est = p_true[0] @ np.linalg.inv(p_est[0]) @ p_est
    r_err = p_est[:, :3, :3] @ np.transpose(p_true[:, :3, :3], (0, 2, 1))
    yaw_deg = np.degrees(Rotation.from_matrix(r_err).as_rotvec()[:, 2])
    return np.rint(t * 30.0).astype(int), yaw_deg, np.linalg.norm(p_est[:, :3, 3] - p_true[:, :3, 3], axis=1)


def compare(house: Path, run: Path, mirror: Path, mirror_run: Path, step: int) -> List[dict]:
    """Rows of both runs' errors at every STEP-th common frame and the last one."""
    f_a, yaw_a, pos_a = anchored_errors(house, run)
    f_b, yaw_b, pos_b = anchored_errors(mirror, mirror_run)
    n = min(len(f_a), len(f_b))
    if not np.array_equal(f_a[:n], f_b[:n]):
        raise SystemExit("the two runs do not hold the same frames")
    return [{"frame": int(f_a[k]), "yaw_deg": float(yaw_a[k]), "mirror_yaw_deg": float(yaw_b[k]),
             "bias_deg": float((yaw_a[k] + yaw_b[k]) / 2), "pos_m": float(pos_a[k]), "mirror_pos_m": float(pos_b[k])}
            for k in sorted(set(range(0, n, step)) | {n - 1})]


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    w = sub.add_parser("write", help="write the mirrored walk")
    w.add_argument("house", type=Path)
    w.add_argument("out", type=Path)
    w.add_argument("--frames", type=int, default=None, help="the first N frames (default all)")
    c = sub.add_parser("compare", help="yaw and position errors of a run and its mirrored run")
    for name in ("house", "run", "mirror", "mirror_run"):
        c.add_argument(name, type=Path)
    c.add_argument("--step", type=int, default=150)
    args = ap.parse_args(argv)
    if args.command == "write" and args.frames is not None and args.frames < 1:
        ap.error(f"--frames must be a positive number of frames, got {args.frames}")
    if args.command == "compare" and args.step < 1:
        ap.error(f"--step must be a positive number of frames, got {args.step}")
    if args.command == "write":
        print("mirrored; run it with --intrinsics " + ",".join(f"{v:g}" for v in write(args.house, args.out, args.frames)))
        return 0
    print("frame   yaw walk  yaw mirror  bias (half the sum)  position walk / mirror")
    for r in compare(args.house, args.run, args.mirror, args.mirror_run, args.step):
        print(f"{r['frame']:5d}  {r['yaw_deg']:+8.3f}°  {r['mirror_yaw_deg']:+9.3f}°  {r['bias_deg']:+9.3f}°"
              f"            {100 * r['pos_m']:.1f} / {100 * r['mirror_pos_m']:.1f} cm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
