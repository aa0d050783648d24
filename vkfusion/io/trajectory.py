"""Camera trajectory files: read, write, auto-detect; quaternion <-> matrix conversions.

All poses are (4, 4) float64 camera-to-world transforms T_world_cam (p_world = T p_cam).
Formats:
  tum:    `timestamp tx ty tz qx qy qz qw` per line, '#' comments (TUM RGB-D).
  log:    Redwood / Open3D `.log`: a line `i i i+1` then four lines of the 4x4 matrix.
  matrix: one row-major 4x4 matrix per line, 16 numbers (Replica traj.txt).
  tq:     `tx ty tz qx qy qz qw` per line (ICL-NUIM pose.txt).
  folder: a folder of `*.pose.txt` files, each a 4x4 matrix on four lines (7-Scenes).
Formats without timestamps are stamped frame number / FRAME_RATE_HZ seconds (frame number: line
position for matrix/tq, the first header number for log, the number in the file name for
folder), the clock the loaders give frames of un-timestamped data sets, so that a data set
folder read as ground truth pairs with the trajectory `vkfusion run` wrote for it.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..errors import DataError
from ..se3 import check_rigid
from .files import atomic_output

PathLike = Union[str, "os.PathLike[str]"]
Trajectory = Tuple[np.ndarray, np.ndarray]
_POSE_FILE = re.compile(r"(\d+)\.pose\.txt$")
_QUAT_NORM_TOL = 1e-2
RIGID_TOL = 1e-3
FRAME_RATE_HZ = 30.0  # clock of frame-numbered data: frame n is at n / FRAME_RATE_HZ seconds


def frame_time_s(number) -> np.ndarray:
    """Timestamp in seconds of frame number(s) `number` of un-timestamped data."""
    return np.asarray(number, dtype=np.float64) / FRAME_RATE_HZ


def frame_number(timestamp_s) -> np.ndarray:
    """Inverse of frame_time_s, rounded to integers."""
    return np.rint(np.asarray(timestamp_s, dtype=np.float64) * FRAME_RATE_HZ).astype(np.int64)


def _rotation():
    """scipy's Rotation, imported on first use: importing it costs the command line about 1 s."""
    from scipy.spatial.transform import Rotation

    return Rotation


def pose_from_tq(t_xyz: Sequence[float], q_xyzw: Sequence[float]) -> np.ndarray:
    """(4, 4) float64 pose from a translation (metres) and a quaternion (x, y, z, w; normalised here)."""
    T = np.eye(4)
    T[:3, :3] = _rotation().from_quat(np.asarray(q_xyzw, dtype=np.float64)).as_matrix()
    T[:3, 3] = t_xyz
    return T


def tq_from_pose(T: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Translation (3,) and unit quaternion (x, y, z, w) with w >= 0 of a (4, 4) pose."""
    q = _rotation().from_matrix(np.asarray(T, dtype=np.float64)[:3, :3]).as_quat()
    return np.asarray(T, dtype=np.float64)[:3, 3].copy(), (q if q[3] >= 0 else -q)


def interpolate_poses(t_src: np.ndarray, poses: np.ndarray, t_query: Sequence[float]) -> List[Optional[np.ndarray]]:
    """Poses at `t_query`: linear translation, slerp rotation between the bracketing poses.

    t_src: (N,) non-decreasing seconds, poses: (N, 4, 4). Query times outside [t_src[0], t_src[-1]]
    give None.
    """
    t_src = np.asarray(t_src, dtype=np.float64)
    tq = np.asarray(t_query, dtype=np.float64)
    out: List[Optional[np.ndarray]] = [None] * len(tq)
    inside = np.flatnonzero((tq >= t_src[0]) & (tq <= t_src[-1]))
    if len(inside) == 0:
        return out
    if len(t_src) == 1:
        for k in inside:
            out[k] = poses[0].copy()
        return out
    i0 = np.clip(np.searchsorted(t_src, tq[inside], side="right") - 1, 0, len(t_src) - 2)
    dt = t_src[i0 + 1] - t_src[i0]
    alpha = np.where(dt > 0, (tq[inside] - t_src[i0]) / np.where(dt > 0, dt, 1.0), 0.0)
    Rotation = _rotation()
    r0 = Rotation.from_matrix(poses[i0, :3, :3])
    rel = r0.inv() * Rotation.from_matrix(poses[i0 + 1, :3, :3])
    rot = (r0 * Rotation.from_rotvec(rel.as_rotvec() * alpha[:, None])).as_matrix()
    trans = poses[i0, :3, 3] + alpha[:, None] * (poses[i0 + 1, :3, 3] - poses[i0, :3, 3])
    for n, k in enumerate(inside):
        T = np.eye(4)
        T[:3, :3] = rot[n]
        T[:3, 3] = trans[n]
        out[k] = T
    return out


def _open_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except IsADirectoryError:
        raise DataError(path, "is a folder, expected a trajectory file") from None
    except UnicodeDecodeError:
        raise DataError(path, "not a text file (cannot decode as UTF-8)") from None
    except OSError as e:
        raise DataError(path, f"cannot read: {e.strerror or e}") from None


def numeric_lines(path: PathLike) -> Iterator[Tuple[int, List[float]]]:
    """(1-based line number, numbers) for each non-blank, non-'#' line; DataError on non-numbers."""
    path = Path(path)
    for lineno, line in enumerate(_open_text(path).splitlines(), start=1):
        text = line.split("#", 1)[0].replace(",", " ").strip()
        if not text:
            continue
        try:
            values = [float(tok) for tok in text.split()]
        except ValueError:
            raise DataError(path, f"line {lineno}: non-numeric value in {line.strip()!r}") from None
        if not np.all(np.isfinite(values)):
            raise DataError(path, f"line {lineno}: non-finite value in {line.strip()!r}")
        yield lineno, values


def _rigid(path: Path, where: str, T: np.ndarray) -> np.ndarray:
    try:
        return check_rigid("pose", T, tol=RIGID_TOL)
    except ValueError as e:
        raise DataError(path, f"{where}: {e}") from None


def _quat_pose(path: Path, lineno: int, t_xyz: Sequence[float], q_xyzw: Sequence[float]) -> np.ndarray:
    norm = float(np.linalg.norm(q_xyzw))
    if abs(norm - 1.0) > _QUAT_NORM_TOL:
        raise DataError(path, f"line {lineno}: quaternion (qx qy qz qw) has norm {norm:.6g}, expected 1")
    return pose_from_tq(t_xyz, q_xyzw)


def _expect(path: Path, lineno: int, values: List[float], n: int, layout: str) -> None:
    if len(values) != n:
        raise DataError(path, f"line {lineno}: expected {n} numbers ({layout}), got {len(values)}")


def _finish(path: Path, stamps: List[float], poses: List[np.ndarray]) -> Trajectory:
    if not poses:
        raise DataError(path, "no poses in file")
    t = np.asarray(stamps, dtype=np.float64)
    bad = np.flatnonzero(np.diff(t) < 0)
    if len(bad):
        raise DataError(path, f"timestamps decrease at pose {bad[0] + 1} ({t[bad[0]]!r} -> {t[bad[0] + 1]!r})")
    return t, np.stack(poses)


def read_tum(path: PathLike) -> Trajectory:
    """TUM trajectory -> (timestamps_s (N,), T_world_cam (N, 4, 4))."""
    path = Path(path)
    stamps, poses = [], []
    for lineno, v in numeric_lines(path):
        _expect(path, lineno, v, 8, "timestamp tx ty tz qx qy qz qw")
        stamps.append(v[0])
        poses.append(_quat_pose(path, lineno, v[1:4], v[4:8]))
    return _finish(path, stamps, poses)


def read_tq(path: PathLike) -> Trajectory:
    """`tx ty tz qx qy qz qw` lines (ICL-NUIM pose.txt) -> (frame_time_s(line index) (N,), poses (N, 4, 4))."""
    path = Path(path)
    poses = []
    for lineno, v in numeric_lines(path):
        _expect(path, lineno, v, 7, "tx ty tz qx qy qz qw")
        poses.append(_quat_pose(path, lineno, v[0:3], v[3:7]))
    return _finish(path, frame_time_s(range(len(poses))), poses)


def read_matrix_lines(path: PathLike) -> Trajectory:
    """One row-major 4x4 per line (Replica traj.txt) -> (frame_time_s(line index) (N,), poses (N, 4, 4))."""
    path = Path(path)
    poses = []
    for lineno, v in numeric_lines(path):
        _expect(path, lineno, v, 16, "row-major 4x4 matrix")
        poses.append(_rigid(path, f"line {lineno}", np.reshape(v, (4, 4))))
    return _finish(path, frame_time_s(range(len(poses))), poses)


def read_log(path: PathLike) -> Trajectory:
    """Redwood `.log` -> (frame_time_s(i) of the `i i i+1` headers (N,), poses (N, 4, 4))."""
    path = Path(path)
    lines = list(numeric_lines(path))
    stamps, poses = [], []
    for k in range(0, len(lines), 5):
        lineno, header = lines[k]
        _expect(path, lineno, header, 3, "'.log' header 'i i i+1'")
        block = lines[k + 1:k + 5]
        if len(block) < 4:
            raise DataError(path, f"line {lineno}: header not followed by four matrix rows (file ends)")
        for row_lineno, row in block:
            _expect(path, row_lineno, row, 4, "one 4x4 matrix row")
        stamps.append(header[0])
        poses.append(_rigid(path, f"lines {block[0][0]}-{block[-1][0]}", np.array([r for _, r in block])))
    return _finish(path, frame_time_s(stamps), poses)


def read_pose_file(path: PathLike) -> np.ndarray:
    """A 4x4 matrix written as four lines of four numbers (7-Scenes frame-NNNNNN.pose.txt)."""
    path = Path(path)
    rows = list(numeric_lines(path))
    if len(rows) != 4 or any(len(r) != 4 for _, r in rows):
        raise DataError(path, f"expected a 4x4 matrix (4 lines of 4 numbers), got {[len(r) for _, r in rows]}")
    return _rigid(path, "matrix", np.array([r for _, r in rows]))


def read_pose_folder(path: PathLike) -> Trajectory:
    """Folder of `*NNNNNN.pose.txt` files -> (frame_time_s(NNNNNN) (N,), poses (N, 4, 4))."""
    path = Path(path)
    files = sorted((int(m.group(1)), p) for p in path.iterdir() if (m := _POSE_FILE.search(p.name)))
    if not files:
        raise DataError(path, "no '*NNNNNN.pose.txt' files in folder")
    return frame_time_s([i for i, _ in files]), np.stack([read_pose_file(p) for _, p in files])


_FOLDER_FILES = ("groundtruth.txt", "trajectory.log", "pose.txt", "traj.txt")


def _folder_trajectory(path: Path) -> Trajectory:
    for name in _FOLDER_FILES:
        if (path / name).is_file():
            return read_trajectory(path / name)
    nested = sorted(path.glob("*/traj.txt"))
    if len(nested) == 1:
        return read_matrix_lines(nested[0])
    if any(_POSE_FILE.search(p.name) for p in path.iterdir()):
        return read_pose_folder(path)
    raise DataError(path, f"no trajectory found in folder (looked for {', '.join(_FOLDER_FILES)}, "
                          "*/traj.txt, *.pose.txt files)")


def read_trajectory(path: PathLike) -> Trajectory:
    """Read any supported trajectory -> (timestamps (N,) float64, T_world_cam (N, 4, 4) float64).

    `path` may be a trajectory file (format sniffed from the first data line: 8 numbers TUM,
    16 matrix, 7 tq, 3 or suffix .log Redwood log), a folder of pose files, or a dataset folder
    holding groundtruth.txt / trajectory.log / pose.txt / traj.txt. Timestamps are seconds: TUM's
    own, frame_time_s(frame number) for the other formats. Raises DataError naming the file (and line) on bad input.
    """
    path = Path(path)
    if not path.exists():
        raise DataError(path, "no such file or folder")
    if path.is_dir():
        return _folder_trajectory(path)
    if path.suffix.lower() == ".log":
        return read_log(path)
    first = next(numeric_lines(path), None)
    if first is None:
        raise DataError(path, "no poses in file")
    readers = {8: read_tum, 16: read_matrix_lines, 7: read_tq, 3: read_log}
    reader = readers.get(len(first[1]))
    if reader is None:
        raise DataError(path, f"line {first[0]}: unrecognised trajectory format, {len(first[1])} numbers; expected "
                              "8 (TUM), 16 (4x4 per line), 7 (tx ty tz qx qy qz qw) or 3 (.log header)")
    return reader(path)


def _check_poses(timestamps: Sequence[float], poses: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    poses = np.asarray(poses, dtype=np.float64)
    t = np.asarray(timestamps, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(t) != len(poses):
        raise ValueError(f"need (N,) timestamps and (N, 4, 4) poses, got {t.shape} and {poses.shape}")
    return t, poses


def write_tum(path: PathLike, timestamps: Sequence[float], poses: np.ndarray) -> None:
    """Write `timestamp tx ty tz qx qy qz qw` lines."""
    t, poses = _check_poses(timestamps, poses)
    with atomic_output(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write("# timestamp tx ty tz qx qy qz qw\n")
        for stamp, T in zip(t, poses):
            xyz, q = tq_from_pose(T)
            f.write(f"{stamp:.6f} " + " ".join(f"{x:.9f}" for x in (*xyz, *q)) + "\n")


def write_matrix_lines(path: PathLike, timestamps: Sequence[float], poses: np.ndarray) -> None:
    """Write one row-major 4x4 per line (timestamps are not stored)."""
    _, poses = _check_poses(timestamps, poses)
    with atomic_output(path) as tmp:
        np.savetxt(tmp, poses.reshape(-1, 16), fmt="%.17g")


def write_log(path: PathLike, timestamps: Sequence[float], poses: np.ndarray) -> None:
    """Write a Redwood `.log`; header `i i i+1` with i = frame_number(timestamp)."""
    t, poses = _check_poses(timestamps, poses)
    with atomic_output(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        for i, T in zip(frame_number(t), poses):
            f.write(f"{i} {i} {i + 1}\n")
            for row in T:
                f.write(" ".join(f"{x:.17g}" for x in row) + "\n")


def write_pose_folder(path: PathLike, timestamps: Sequence[float], poses: np.ndarray) -> None:
    """Write `frame-NNNNNN.pose.txt` files (N = frame_number(timestamp)) into folder `path` (created)."""
    t, poses = _check_poses(timestamps, poses)
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    for i, T in zip(frame_number(t), poses):
        with atomic_output(folder / f"frame-{i:06d}.pose.txt") as tmp:
            np.savetxt(tmp, T, fmt="%.17g")


_WRITERS = {"tum": write_tum, "matrix": write_matrix_lines, "log": write_log, "folder": write_pose_folder}


def write_trajectory(path: PathLike, timestamps: Sequence[float], poses: np.ndarray,
                     fmt: Optional[str] = None) -> None:
    """Write a trajectory; fmt one of tum, matrix, log, folder (default: log for `.log`, else tum).

    Each file is written under a temporary name and renamed, so a failure leaves no partial file."""
    if fmt is None:
        fmt = "log" if Path(path).suffix.lower() == ".log" else "tum"
    if fmt not in _WRITERS:
        raise ValueError(f"unknown trajectory format {fmt!r}; use one of {sorted(_WRITERS)}")
    _WRITERS[fmt](path, timestamps, poses)
