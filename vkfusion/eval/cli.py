"""`vkfusion eval --gt GT TRAJ [--plot out.png]`: print ATE and RPE as JSON."""
from __future__ import annotations

import argparse
import json
import sys

from ..errors import DataError, error_line
from .metrics import ate, rpe
from .plot import plot_trajectories


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `eval` subcommand to an argparse subparsers object; sets func=run."""
    p = subparsers.add_parser("eval", help="ATE/RPE of an estimated trajectory against ground truth",
                              description="Print ATE (after SE(3) Umeyama alignment) and RPE as JSON.")
    p.add_argument("traj", help="estimated trajectory (TUM, .log, 4x4-per-line, pose folder)")
    p.add_argument("--gt", required=True, help="ground truth: trajectory file, pose folder or data set folder")
    p.add_argument("--plot", metavar="PNG", help="also write a plot of both trajectories (default: no plot)")
    p.add_argument("--max-difference", type=float, default=0.02,
                   help="timestamp association tolerance in seconds (default 0.02; evo uses 0.01)")
    p.add_argument("--delta", type=float, default=1.0,
                   help="RPE step in seconds; frame-numbered formats are stamped frame / 30 Hz (default 1.0)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Evaluate, print one JSON object on stdout, return 0. Bad input raises DataError.

    Output keys: gt, traj, ate {rmse, mean, median, std, min, max, pairs} (m), rpe {trans_* m,
    rot_* deg, pairs, delta} or null with rpe_error when the trajectory is shorter than delta,
    plot (the PNG written, or null with plot_error). When the plot cannot be written the JSON is
    still printed, the error goes to stderr as one line and the status is 2.
    """
    result = {"gt": args.gt, "traj": args.traj, "ate": ate(args.gt, args.traj, args.max_difference)}
    try:
        result["rpe"] = rpe(args.gt, args.traj, args.delta, args.max_difference)
    except DataError as e:
        result["rpe"], result["rpe_error"] = None, str(e)
    plot_error = None
    if args.plot:
        try:
            result["plot"] = str(plot_trajectories(args.gt, args.traj, args.plot, args.max_difference))
        except OSError as exc:
            plot_error = error_line(exc)
            result["plot"], result["plot_error"] = None, plot_error
    print(json.dumps(result, indent=2))
    if plot_error is not None:
        print(f"vkfusion: error: {plot_error}", file=sys.stderr)
        return 2
    return 0
