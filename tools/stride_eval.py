"""Real sequences made faster by reading every K-th frame: does tracking hold, and does it say so?

    OPENBLAS_NUM_THREADS=1 python tools/stride_eval.py DATA[:K,K,...] [DATA[:K,...] ...] --out DIR
        [--frames N] [--config FILE] [--json FILE] [-- extra vkfusion run flags]

For each DATA and stride K (default 1), runs `vkfusion run DATA --stride K --out DIR/<name>-s<K>
--log ...` with defaults otherwise (plus --config and the flags after `--`), then scores the run
against the data set's ground truth: ATE (SE(3)-aligned RMSE), frames lost, the largest error, and
how many frames more than 10 cm off (aligned as ATE aligns) were reported `tracked` and how many
were in the trajectory at all (tracked, degenerate, reacquired or relocalised). The 7-Scenes
kitchen read with --stride 12 is real frames moving 12x faster: the issue's hard case.
Ground truth only scores; nothing of it reaches the run.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

OFF_M = 0.10  # a frame this far from the truth must not be reported tracked


def parse_case(text: str) -> tuple[str, list[int]]:
    """'DATA:1,4,8' -> ('DATA', [1, 4, 8]); 'DATA' -> ('DATA', [1])."""
    data, sep, strides = text.rpartition(":")
    if not sep or not strides.replace(",", "").isdigit():
        return text, [1]
    ks = [int(k) for k in strides.split(",") if k]
    if not ks or any(k < 1 for k in ks):
        raise argparse.ArgumentTypeError(f"strides must be positive integers: {text!r}")
    return data, ks


def run_dir_name(data: str, stride: int) -> str:
    return f"{Path(data.rstrip('/')).name}-s{stride}"


def run_case(data: str, stride: int, out: Path, frames, extra: list[str]) -> Path:
    run = out / run_dir_name(data, stride)
    cmd = [sys.executable, "-m", "vkfusion", "run", data, "--out", str(run), "--stride", str(stride),
           "--log", str(run / "frames.csv"), "--no-picture", *extra]
    if frames is not None:
        cmd += ["--frames", str(frames)]
    subprocess.run(cmd, check=False, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    return run


def states_of(run: Path) -> dict[float, str]:
    """timestamp -> state from the run's frame log."""
    with open(run / "frames.csv", newline="") as f:
        return {round(float(r["timestamp_s"]), 6): r["state"] for r in csv.DictReader(f)}


def score(data: str, run: Path) -> dict:
    """ATE, lost, largest error and the frames more than OFF_M off (reported tracked / in the trajectory)."""
    from vkfusion.errors import DataError
    from vkfusion.eval.metrics import matched, umeyama_se3
    from vkfusion.loaders import open as open_data

    with open_data(data) as loader:
        gt = loader.ground_truth()
    summary = json.loads((run / "summary.json").read_text())
    states = states_of(run)
    try:
        t, p_gt, p_est = matched(gt, run / "trajectory.txt")
    except DataError as exc:  # too few tracked poses to score (ICL-NUIM's five frames lose four)
        return {"run": str(run), "frames": summary["frames"], "lost": summary["lost"], "error": str(exc),
                "fps": summary.get("fps"), "warnings": summary.get("warnings", [])}
    A = umeyama_se3(p_est[:, :3, 3], p_gt[:, :3, 3])
    err = np.linalg.norm(p_gt[:, :3, 3] - (p_est[:, :3, 3] @ A[:3, :3].T + A[:3, 3]), axis=1)
    state = [states.get(round(float(s), 6), "?") for s in t]
    off = err > OFF_M
    return {"run": str(run), "frames": summary["frames"], "lost": summary["lost"],
            "degenerate": summary.get("degenerate", 0), "ate_m": float(np.sqrt(np.mean(err ** 2))),
            "max_m": float(err.max()), "frames_off": int(off.sum()),
            "off_reported_tracked": int(sum(o and s in ("tracked", "initialised") for o, s in zip(off, state))),
            "fps": summary.get("fps"), "warnings": summary.get("warnings", []),
            "states": {s: state.count(s) for s in sorted(set(state))}}


def print_table(rows: list[dict]) -> None:
    print(f"{'run':<44} {'frames':>6} {'lost':>5} {'ATE cm':>7} {'max cm':>7} {'>10cm':>6} {'tracked':>8} {'fps':>6}")
    for r in rows:
        if "error" in r:
            print(f"{Path(r['run']).name:<44} {r['frames']:>6} {r['lost']:>5}  not scored: {r['error']}")
            continue
        print(f"{Path(r['run']).name:<44} {r['frames']:>6} {r['lost']:>5} {100 * r['ate_m']:>7.2f} "
              f"{100 * r['max_m']:>7.1f} {r['frames_off']:>6} {r['off_reported_tracked']:>8} {r['fps'] or 0:>6.2f}")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cases", nargs="+", type=parse_case, help="DATA or DATA:K,K,... (strides)")
    ap.add_argument("--out", type=Path, required=True, help="folder for the runs")
    ap.add_argument("--frames", type=int, default=None, help="at most this many frames per run")
    ap.add_argument("--config", default=None, help="a TOML file for every run (vkfusion run --config)")
    ap.add_argument("--score-only", action="store_true", help="score the runs already in --out")
    ap.add_argument("--json", type=Path, default=None, help="also write every figure here")
    args = ap.parse_args(argv)
    if args.config:
        extra = ["--config", args.config, *extra]
    rows = []
    for data, strides in args.cases:
        for k in strides:
            run = args.out / run_dir_name(data, k) if args.score_only else run_case(data, k, args.out, args.frames, extra)
            rows.append(score(data, run))
    print_table(rows)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
