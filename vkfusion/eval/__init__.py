"""Trajectory evaluation: ATE, RPE and plots."""
from .metrics import ate, rpe, umeyama_se3
from .plot import plot_trajectories

__all__ = ["ate", "rpe", "umeyama_se3", "plot_trajectories"]
