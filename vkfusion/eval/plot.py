"""Trajectory plots (matplotlib, Agg, imported on first use)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import numpy as np

from ..io.files import atomic_output
from .metrics import TrajectoryLike, aligned


def plot_trajectories(gt: TrajectoryLike, est: TrajectoryLike, path: Union[str, "os.PathLike[str]"],
                      max_difference: float = 0.02) -> Path:
    """PNG of ground truth and SE(3)-aligned estimate, projected on gt's two widest world axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x_gt, x_est = aligned(gt, est, max_difference)
    a, b = sorted(np.argsort(np.ptp(x_gt, axis=0))[-2:])
    fig = Figure(figsize=(6, 6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(x_gt[:, a], x_gt[:, b], "-", color="black", label="ground truth")
    ax.plot(x_est[:, a], x_est[:, b], "-", color="tab:red", label="estimate (aligned)")
    ax.set_xlabel(f"{'xyz'[a]} [m]")
    ax.set_ylabel(f"{'xyz'[b]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    return Path(path)
