"""Plot map memory against frame index from one or more CSV files.

    python tools/plot_memory.py run1.csv [run2.csv ...] [--label A --label B] --out memory.png

Each CSV has a header and the columns frame, device_bytes, host_bytes, and optionally
budget_bytes. Device memory (top) and host memory (bottom) are drawn in MiB, one colour per file;
where a file has budget_bytes (0: none), its budget is a dashed line on the device panel.
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

MIB = float(1 << 20)
REQUIRED = ("frame", "device_bytes", "host_bytes")


def read_memory_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of `path` as float64 arrays (N,): frame, device_bytes, host_bytes[, budget_bytes]."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no rows")
    missing = [c for c in REQUIRED if c not in rows[0]]
    if missing:
        raise SystemExit(f"{path}: missing column(s) {', '.join(missing)} (has {', '.join(rows[0])})")
    columns = [c for c in (*REQUIRED, "budget_bytes") if c in rows[0]]
    try:
        return {c: np.array([float(r[c]) if r[c] not in ("", None) else np.nan for r in rows]) for c in columns}
    except ValueError as e:
        raise SystemExit(f"{path}: {e}") from None


def plot(series: list[tuple[str, dict[str, np.ndarray]]], out: Path) -> None:
    """Draw each (label, columns) into the PNG `out`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (dev, host) = plt.subplots(2, 1, sharex=True, figsize=(9, 6), height_ratios=(2, 1))
    for k, (label, data) in enumerate(series):
        color = f"C{k}"
        dev.plot(data["frame"], data["device_bytes"] / MIB, color=color, label=label)
        host.plot(data["frame"], data["host_bytes"] / MIB, color=color, label=label)
        budget = data.get("budget_bytes")
        if budget is not None and np.any(np.isfinite(budget) & (budget > 0)):  # 0: no budget
            dev.plot(data["frame"], budget / MIB, color=color, linestyle="--", linewidth=1, label=f"{label} budget")
    dev.set_ylabel("device map memory (MiB)")
    host.set_ylabel("host map memory (MiB)")
    host.set_xlabel("frame")
    for ax in (dev, host):
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    dev.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", nargs="+", type=Path, help="CSV files: frame,device_bytes,host_bytes[,budget_bytes]")
    ap.add_argument("--label", action="append", default=[], help="one label per CSV, in order (default: file name)")
    ap.add_argument("--out", required=True, type=Path, help="PNG to write")
    args = ap.parse_args(argv)
    if args.label and len(args.label) != len(args.csv):
        ap.error(f"{len(args.label)} --label for {len(args.csv)} CSV files")
    labels = args.label or [p.stem for p in args.csv]
    plot([(label, read_memory_csv(p)) for label, p in zip(labels, args.csv)], args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
