"""Trajectory plots (matplotlib, Agg, imported on first use)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import numpy as np

from ..io.files import atomic_output
from .metrics import TrajectoryLike, aligned, stats


def trajectory_figure(gt: TrajectoryLike, est: TrajectoryLike, max_difference: float = 0.02):
    """matplotlib Figure: ground truth and SE(3)-aligned estimate projected on gt's two widest
    world axes (left), the aligned position error over time in seconds since the first matched
    pose (right); the title gives the ATE RMSE and the number of matched poses."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    t, x_gt, x_est = aligned(gt, est, max_difference)
    error_m = np.linalg.norm(x_gt - x_est, axis=1)
    a, b = sorted(np.argsort(np.ptp(x_gt, axis=0))[-2:])
    fig = Figure(figsize=(11, 5), layout="constrained")
    FigureCanvasAgg(fig)
    path, over_time = fig.subplots(1, 2, width_ratios=(1, 1.2))
    path.plot(x_gt[:, a], x_gt[:, b], "-", color="black", label="ground truth")
    path.plot(x_est[:, a], x_est[:, b], "-", color="tab:red", label="estimate (aligned)")
    path.set_xlabel(f"{'xyz'[a]} [m]")
    path.set_ylabel(f"{'xyz'[b]} [m]")
    path.set_aspect("equal", adjustable="datalim")
    for axis in (path.xaxis, path.yaxis):
        axis.set_major_locator(MaxNLocator(5))
    path.legend()
    over_time.plot(t - t[0], error_m * 100, "-", color="tab:red")
    over_time.set_xlabel("time since the first matched pose [s]")
    over_time.set_ylabel("aligned position error [cm]")
    over_time.ticklabel_format(axis="both", style="plain", useOffset=False)
    over_time.grid(True, alpha=0.3)
    fig.suptitle(f"ATE RMSE {stats(error_m)['rmse'] * 100:.2f} cm over {len(t)} poses "
                 f"({t[-1] - t[0]:.1f} s)")
    return fig


def plot_trajectories(gt: TrajectoryLike, est: TrajectoryLike, path: Union[str, "os.PathLike[str]"],
                      max_difference: float = 0.02) -> Path:
    """Write `trajectory_figure` as a PNG to `path`; returns the path."""
    fig = trajectory_figure(gt, est, max_difference)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    return Path(path)
