"""Small data sets written into tmp_path by the tests."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image

from vkfusion.io.trajectory import pose_from_tq, tq_from_pose

W, H = 32, 24


def depth_raw(value: int = 5000, shape=(H, W)) -> np.ndarray:
    """(H, W) uint16 ramp around `value` with one invalid (0) pixel."""
    raw = (value + np.arange(shape[0] * shape[1]).reshape(shape) % 50).astype(np.uint16)
    raw[0, 0] = 0
    return raw


def write_png16(path: Path, raw: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(raw.astype(np.uint16)).save(path)
    return path


def write_rgb(path: Path, shape=(H, W), value: int = 100) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full((*shape, 3), value, np.uint8)).save(path)
    return path


def poses(n: int) -> np.ndarray:
    """(n, 4, 4) camera-to-world poses moving along x and yawing slowly."""
    out = []
    for i in range(n):
        angle = 0.05 * i
        out.append(pose_from_tq([0.1 * i, 0.02 * i, 1.0], [0.0, np.sin(angle / 2), 0.0, np.cos(angle / 2)]))
    return np.stack(out)


def tum_folder(root: Path, n: int = 4, name: str = "rgbd_dataset_freiburg1_fake", gt: bool = True) -> Path:
    folder = root / name
    t0 = 100.0
    depth_lines, rgb_lines = [], []
    for i in range(n):
        t = t0 + i / 30
        write_png16(folder / "depth" / f"{t:.6f}.png", depth_raw(5000 + 100 * i))
        write_rgb(folder / "rgb" / f"{t + 0.001:.6f}.png", value=10 * i)
        depth_lines.append(f"{t:.6f} depth/{t:.6f}.png")
        rgb_lines.append(f"{t + 0.001:.6f} rgb/{t + 0.001:.6f}.png")
    (folder / "depth.txt").write_text("# depth\n" + "\n".join(depth_lines) + "\n")
    (folder / "rgb.txt").write_text("# rgb\n" + "\n".join(rgb_lines) + "\n")
    if gt:
        stamps = t0 - 0.01 + np.arange(3 * n + 3) * 0.01
        write_tum_lines(folder / "groundtruth.txt", stamps, poses(len(stamps)))
    return folder


def write_tum_lines(path: Path, stamps: Sequence[float], P: np.ndarray) -> None:
    lines = []
    for t, T in zip(stamps, P):
        xyz, q = tq_from_pose(T)
        lines.append(f"{t:.6f} " + " ".join(f"{v:.9f}" for v in (*xyz, *q)))
    path.write_text("\n".join(lines) + "\n")


def seven_scenes_folder(root: Path, n: int = 3, intrinsics: bool = True) -> Path:
    folder = root / "seq-01"
    folder.mkdir(parents=True)
    for i, T in enumerate(poses(n)):
        write_png16(folder / f"frame-{i:06d}.depth.png", depth_raw(1500 + i))
        np.savetxt(folder / f"frame-{i:06d}.pose.txt", T)
    if intrinsics:
        np.savetxt(folder / "camera-intrinsics.txt", [[30.0, 0, 15.5], [0, 30.0, 11.5], [0, 0, 1]])
    return folder


def redwood_folder(root: Path, n: int = 3) -> Path:
    folder = root / "redwood"
    for i in range(n):
        write_png16(folder / "depth" / f"{i:05d}.png", depth_raw(1500 + i))
        write_rgb(folder / "color" / f"{i:05d}.jpg")
    (folder / "camera_primesense.json").write_text(
        '{"width": 32, "height": 24, "intrinsic_matrix": [30, 0, 0, 0, 30, 0, 15.5, 11.5, 1]}')
    with open(folder / "trajectory.log", "w") as f:
        for i, T in enumerate(poses(n)):
            f.write(f"{i} {i} {i + 1}\n")
            np.savetxt(f, T)
    return folder


def icl_folder(root: Path, n: int = 3) -> Path:
    folder = root / "icl"
    lines = []
    for i, T in enumerate(poses(n)):
        write_png16(folder / "depth" / f"{i + 1}.png", depth_raw(10000 + i))
        write_rgb(folder / "color" / f"{i + 1}.png")
        xyz, q = tq_from_pose(T)
        lines.append(" ".join(f"{v:.9f}" for v in (*xyz, *q)))
    (folder / "pose.txt").write_text("\n".join(lines) + "\n")
    return folder


def replica_folder(root: Path, n: int = 3) -> Path:
    folder = root / "replica"
    scene = folder / "room0"
    for i in range(n):
        write_png16(scene / "results" / f"depth{i:06d}.png", depth_raw(13000 + i))
        write_rgb(scene / "results" / f"frame{i:06d}.jpg")
    np.savetxt(scene / "traj.txt", poses(n).reshape(n, 16))
    (folder / "cam_params.json").write_text(
        '{"camera": {"w": 32, "h": 24, "fx": 30.0, "fy": 30.0, "cx": 15.5, "cy": 11.5, "scale": 6553.5}}')
    return folder


def sun3d_folder(root: Path, n: int = 3, first: int = 935) -> Path:
    """root/sun3d-fake/{camera-intrinsics.txt, seq-a/, seq-b/}: frames numbered from `first` with
    registered colour, the intrinsics one folder up (3DMatch's SUN3D layout). Returns seq-a."""
    top = root / "sun3d-fake"
    for name in ("seq-a", "seq-b"):
        folder = top / name
        for k, T in enumerate(poses(n)):
            i = first + k
            write_png16(folder / f"frame-{i:06d}.depth.png", depth_raw(1500 + k))
            write_rgb(folder / f"frame-{i:06d}.color.png", value=20 * k)
            np.savetxt(folder / f"frame-{i:06d}.pose.txt", T)
    np.savetxt(top / "camera-intrinsics.txt", [[30.0, 0, 15.5], [0, 30.0, 11.5], [0, 0, 1]])
    return top / "seq-a"
