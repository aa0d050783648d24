"""ATE and RPE of an estimated camera trajectory against ground truth."""
from __future__ import annotations

import os
from typing import Dict, Tuple, Union

import numpy as np

from ..errors import DataError
from ..io.associate import associate
from ..io.trajectory import read_trajectory

TrajectoryLike = Union[str, "os.PathLike[str]", Tuple[np.ndarray, np.ndarray]]
MIN_PAIRS = 3


def load(traj: TrajectoryLike) -> Tuple[np.ndarray, np.ndarray, str]:
    """(timestamps (N,), T_world_cam (N, 4, 4), name) from a path or a (timestamps, poses) pair."""
    if isinstance(traj, tuple):
        t, poses = (np.asarray(a, dtype=np.float64) for a in traj)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4) or t.shape != (len(poses),):
            raise ValueError(f"need (N,) timestamps and (N, 4, 4) poses, got {t.shape} and {poses.shape}")
        return t, poses, "<array>"
    t, poses = read_trajectory(traj)
    return t, poses, os.fspath(traj)


def matched(gt: TrajectoryLike, est: TrajectoryLike, max_difference: float = 0.02):
    """Associated (timestamps (M,), gt poses (M, 4, 4), est poses (M, 4, 4)) by TUM's rule.

    Frame-numbered formats carry frame_time_s(frame number) (vkfusion.io.trajectory), the clock
    the loaders give such data, so they match frame to frame with each other and with the
    trajectory `vkfusion run` wrote for that data set.
    DataError (naming the estimate) when fewer than 3 pairs match.
    """
    t_gt, p_gt, gt_name = load(gt)
    t_est, p_est, est_name = load(est)
    order = np.argsort(t_gt, kind="stable")
    pairs = associate(t_est, t_gt[order], max_difference)
    if len(pairs) < MIN_PAIRS:
        raise DataError(est_name, f"only {len(pairs)} poses match ground truth {gt_name} within "
                                  f"{max_difference} s (need {MIN_PAIRS}); are both timestamped the same way?")
    i_est = np.array([i for i, _ in pairs])
    i_gt = order[[j for _, j in pairs]]
    return t_est[i_est], p_gt[i_gt], p_est[i_est]


def umeyama_se3(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(4, 4) rigid T minimising sum |dst - T src|^2 for (N, 3) point sets (Umeyama, no scale)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    cov = (dst - mu_d).T @ (src - mu_s) / len(src)
    U, _, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    T = np.eye(4)
    T[:3, :3] = U @ S @ Vt
    T[:3, 3] = mu_d - T[:3, :3] @ mu_s
    return T


def stats(errors: np.ndarray) -> Dict[str, float]:
    """rmse, mean, median, std (population), min, max of a 1-D error array."""
    e = np.asarray(errors, dtype=np.float64)
    return {"rmse": float(np.sqrt(np.mean(e ** 2))), "mean": float(np.mean(e)), "median": float(np.median(e)),
            "std": float(np.std(e)), "min": float(np.min(e)), "max": float(np.max(e))}


def aligned(gt: TrajectoryLike, est: TrajectoryLike, max_difference: float = 0.02):
    """(timestamps (M,), gt positions (M, 3), est positions aligned to gt by Umeyama SE(3) (M, 3))
    of the matched poses."""
    t, p_gt, p_est = matched(gt, est, max_difference)
    T = umeyama_se3(p_est[:, :3, 3], p_gt[:, :3, 3])
    return t, p_gt[:, :3, 3], p_est[:, :3, 3] @ T[:3, :3].T + T[:3, 3]


def ate(gt: TrajectoryLike, est: TrajectoryLike, max_difference: float = 0.02) -> Dict[str, float]:
    """Absolute trajectory error in metres after SE(3) Umeyama alignment of est onto gt.

    gt, est: trajectory files/folders (any read_trajectory format) or (timestamps, poses).
    Returns rmse, mean, median, std, min, max (metres), pairs (number of matched poses) and poses
    (number of estimated poses); equals `evo_ape tum GT EST --align` with the same max_difference.
    """
    _, x_gt, x_est = aligned(gt, est, max_difference)
    out: Dict[str, float] = stats(np.linalg.norm(x_gt - x_est, axis=1))
    out["pairs"] = len(x_gt)
    out["poses"] = len(load(est)[0])
    return out


def _relative(P: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    return np.linalg.inv(P[i]) @ P[j]


def rpe(gt: TrajectoryLike, est: TrajectoryLike, delta_s: float = 1.0,
        max_difference: float = 0.02) -> Dict[str, float]:
    """Relative pose error over a time step of `delta_s` (TUM evaluate_rpe.py style).

    For each matched pose i, j is the first matched pose with t_j >= t_i + delta_s; the error is
    E = (G_i^-1 G_j)^-1 (P_i^-1 P_j). Frame-numbered formats are stamped frame / 30 Hz, so there
    delta_s=1/30 pairs consecutive frames (as evo_rpe --delta 1 --delta_unit f).
    Returns trans_{rmse,mean,median,std,min,max} in metres, rot_{...} in degrees, pairs, delta.
    """
    t, p_gt, p_est = matched(gt, est, max_difference)
    i = np.arange(len(t))
    j = np.searchsorted(t, t + delta_s - 1e-9, side="left")
    keep = j < len(t)
    if not keep.any():
        raise DataError(None, f"trajectory spans {t[-1] - t[0]:.3g} s, shorter than the RPE step of {delta_s:g} s")
    i, j = i[keep], j[keep]
    E = np.linalg.inv(_relative(p_gt, i, j)) @ _relative(p_est, i, j)
    cos = np.clip((np.trace(E[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    out: Dict[str, float] = {f"trans_{k}": v for k, v in stats(np.linalg.norm(E[:, :3, 3], axis=1)).items()}
    out.update({f"rot_{k}": v for k, v in stats(np.degrees(np.arccos(cos))).items()})
    out["pairs"] = int(len(i))
    out["delta"] = float(delta_s)
    return out
