"""`vkfusion eval --gt GT TRAJ [--plot out.png]`: print ATE and RPE as JSON."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import DataError, error_line
from .metrics import ate, rpe
from .plot import plot_trajectories


MIN_MATCHED_SHARE = 0.9  # fewer of the estimated poses matched to ground truth: a warning
WRONG_GT_SHARE = 0.5  # fewer than this: most likely the wrong ground truth, exit FEW_MATCHED_EXIT
FEW_MATCHED_EXIT = 4


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the `eval` subcommand to an argparse subparsers object; sets func=run."""
    p = subparsers.add_parser("eval", help="ATE/RPE of an estimated trajectory against ground truth",
                              description="Print ATE (after SE(3) Umeyama alignment) and RPE as JSON.",
                              epilog=f"A warning says when fewer than {MIN_MATCHED_SHARE:.0%} of the estimated "
                                     f"poses matched a ground-truth pose. Exit status: 0 evaluated; "
                                     f"{FEW_MATCHED_EXIT} evaluated, but fewer than {WRONG_GT_SHARE:.0%} matched "
                                     "(most likely the wrong ground truth); 2 bad input or the plot not written")
    p.add_argument("traj", help="estimated trajectory (TUM, .log, 4x4-per-line, pose folder), or a `vkfusion run` "
                                "output folder (its trajectory.txt)")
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

    Output keys: gt, traj, ate {rmse, mean, median, std, min, max (m), pairs, poses}, rpe {trans_* m,
    rot_* deg, pairs, delta} or null with rpe_error when the trajectory is shorter than delta,
    plot (the PNG written, or null with plot_error), warnings (fewer than MIN_MATCHED_SHARE of the
    estimated poses matched; each also one stderr line; under WRONG_GT_SHARE the status is
    FEW_MATCHED_EXIT). When the plot
    cannot be written the JSON is still printed, the error goes to stderr as one line and the
    status is 2.
    """
    traj = Path(args.traj)
    if traj.is_dir() and (traj / "trajectory.txt").is_file():
        traj = traj / "trajectory.txt"
    args.traj = str(traj)
    result = {"gt": args.gt, "traj": args.traj, "ate": ate(args.gt, args.traj, args.max_difference), "warnings": []}
    pairs, poses = result["ate"]["pairs"], result["ate"]["poses"]
    wrong_gt = pairs < WRONG_GT_SHARE * poses
    if pairs < MIN_MATCHED_SHARE * poses:
        why = ("most likely this is not the ground truth of this sequence" if wrong_gt
               else "the ATE and RPE cover those")
        result["warnings"].append(f"only {pairs} of the {poses} estimated poses ({pairs / poses:.0%}) matched a "
                                  f"ground-truth pose within {args.max_difference:g} s: {why}")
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
    for warning in result["warnings"]:
        print(f"vkfusion: warning: {warning}", file=sys.stderr)
    if plot_error is not None:
        print(f"vkfusion: error: {plot_error}", file=sys.stderr)
        return 2
    return FEW_MATCHED_EXIT if wrong_gt else 0
