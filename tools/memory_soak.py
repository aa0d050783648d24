"""Memory soak: does a long KinectFusion run leak host or device memory?

    OPENBLAS_NUM_THREADS=1 python tools/memory_soak.py [--frames 2000] [--distinct 100] [--static]
        [--map sparse|dense] [--voxel M] [--out DIR]
    OPENBLAS_NUM_THREADS=1 python tools/memory_soak.py --data DATA [--voxel M] [--out DIR]

Renders `--distinct` synthetic-room frames (320x240 by default) once, then feeds KinectFusion
`--frames` frames ping-ponging over them (0, 1, ..., 99, 98, ..., 1, 0, 1, ...), so the camera
motion stays continuous and tracking never has to jump, or with --static the first frame again
and again (a camera that does not move); the fusion is never reset. The map is FusionConfig's
default (sparse) or, with --map dense, a dense box around the room. Every
`--every` frames (50) it samples host RSS (/proc/self/status VmRSS) and the device memory
held (KinectFusion.context.allocated_bytes, live Vulkan buffer bytes). Prints the samples,
writes DIR/memory_soak.csv and DIR/memory_soak.png, and reports growth = last sample minus the
first sample at or after frame `--settle` (100). Exit status 1 when RSS grows by more than
`--max-rss-growth` MiB (20) or the device memory changes at all after `--settle` frames.

With --data, a real sequence (any folder vkfusion.loaders.open reads) is fused once, frame by
frame, and the samples report how the map's memory follows the scene (no verdict: exit status 0).
--voxel sets FusionConfig.voxel_size_m (sparse map).
"""
from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Sequence


MIB = 1024.0 * 1024.0


def ping_pong(k: int, n: int) -> int:
    """Index of the k-th frame when walking 0..n-1 forward, then back, and so on (no repeats at the ends)."""
    if n < 1:
        raise ValueError(f"need n >= 1, got {n}")
    if n == 1:
        return 0
    period = 2 * (n - 1)
    j = k % period
    return j if j < n else period - j


def status_bytes(status_text: str, key: str) -> int:
    """The `key` line (e.g. VmRSS, VmHWM) of /proc/<pid>/status text, in bytes."""
    for line in status_text.splitlines():
        if line.startswith(f"{key}:"):
            value, unit = line.split()[1:3]
            assert unit.lower() == "kb", unit
            return int(value) * 1024
    raise ValueError(f"no {key} line")


def vm_rss_bytes(status_text: str) -> int:
    """VmRSS of /proc/<pid>/status text, in bytes."""
    return status_bytes(status_text, "VmRSS")


def growth(samples: Sequence[dict], settle: int, key: str) -> float:
    """last - first value of `key` among samples at frame >= settle (0 when fewer than two)."""
    later = [s for s in samples if s["frame"] >= settle]
    return float(later[-1][key] - later[0][key]) if len(later) >= 2 else 0.0


def device_changed(samples: Sequence[dict], settle: int) -> bool:
    """True when the device bytes differ between any two samples at frame >= settle."""
    later = {s["device_bytes"] for s in samples if s["frame"] >= settle}
    return len(later) > 1


def verdict(samples: Sequence[dict], settle: int, max_rss_growth_mib: float) -> tuple[bool, str]:
    rss = growth(samples, settle, "rss_bytes") / MIB
    dev = growth(samples, settle, "device_bytes") / MIB
    changed = device_changed(samples, settle)
    ok = rss <= max_rss_growth_mib and not changed
    text = (f"growth after frame {settle}: host RSS {rss:+.2f} MiB (limit {max_rss_growth_mib:g}), "
            f"device {dev:+.3f} MiB ({'changed' if changed else 'constant'}) -> {'PASS' if ok else 'FAIL'}")
    return ok, text


def plot(samples: Sequence[dict], path: Path, settle: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = [s["frame"] for s in samples]
    fig, (a, b) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    a.plot(f, [s["rss_bytes"] / MIB for s in samples], marker=".")
    a.set_ylabel("host RSS (MiB)")
    b.plot(f, [s["device_bytes"] / MIB for s in samples], marker=".", color="tab:orange")
    b.set_ylabel("device buffers (MiB)")
    b.set_xlabel("frames processed")
    for ax in (a, b):
        ax.axvline(settle, color="grey", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    a.set_title("vkfusion memory soak")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--distinct", type=int, default=100, help="distinct synthetic frames (ping-ponged)")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--every", type=int, default=50, help="sample every N frames")
    ap.add_argument("--settle", type=int, default=100, help="growth is measured from this frame on")
    ap.add_argument("--max-rss-growth", type=float, default=20.0, help="MiB")
    ap.add_argument("--static", action="store_true", help="the first frame every time (a static camera)")
    ap.add_argument("--map", choices=("sparse", "dense"), default="sparse", help="the map (default sparse)")
    ap.add_argument("--voxel", type=float, default=None, help="voxel edge in metres (sparse map)")
    ap.add_argument("--data", default=None, help="fuse this real sequence once instead (reports, no verdict)")
    ap.add_argument("--out", default="soak-out")
    args = ap.parse_args()
    if args.frames < args.settle + args.every and args.data is None:
        ap.error(f"--frames must be at least --settle + --every ({args.settle + args.every})")
    if args.map == "dense" and (args.voxel is not None or args.data is not None):
        ap.error("--voxel and --data use the sparse map")

    from vkfusion.config import FusionConfig
    from vkfusion.eval.scene_volume import room_volume_in_first_camera
    from vkfusion.frame import Frame
    from vkfusion.fusion import KinectFusion
    from vkfusion.loaders import SyntheticLoader, open as open_data

    t0 = time.perf_counter()
    sparse = FusionConfig() if args.voxel is None else FusionConfig(voxel_size_m=args.voxel)
    if args.data is not None:
        loader = open_data(args.data)
        config = sparse
    else:
        loader = SyntheticLoader(n_frames=1 if args.static else args.distinct, width=args.width, height=args.height)
        frames = [(f.depth_m, f.color) for f in loader]
        config = room_volume_in_first_camera(loader.sequence) if args.map == "dense" else sparse
    fusion = KinectFusion(loader.intrinsics, config)
    print(f"{'opened ' + args.data if args.data else f'rendered {len(frames)} frames {args.width}x{args.height}'} "
          f"in {time.perf_counter() - t0:.0f} s; {fusion.volume.summary()}, device {fusion.device_name}", flush=True)

    def sample(k: int, start: float) -> dict:
        s = {"frame": k, "rss_bytes": vm_rss_bytes(Path("/proc/self/status").read_text()),
             "device_bytes": int(fusion.context.allocated_bytes), "elapsed_s": time.perf_counter() - start}
        print(f"frame {k:5d}  RSS {s['rss_bytes'] / MIB:8.1f} MiB  device {s['device_bytes'] / MIB:8.2f} MiB  "
              f"{s['elapsed_s']:6.0f} s", flush=True)
        return s

    start = time.perf_counter()
    samples = [sample(0, start)]
    lost = 0
    stream = iter(loader) if args.data is not None else (
        Frame(k, k / 30.0, *frames[ping_pong(k, len(frames))]) for k in range(args.frames))
    for k, frame in enumerate(stream):
        lost += not fusion.process(frame).tracked
        if (k + 1) % args.every == 0:
            samples.append(sample(k + 1, start))
    n_frames = k + 1
    print(f"map after the run: {fusion.volume.summary()}")
    wall = time.perf_counter() - start

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "memory_soak.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["frame", "rss_bytes", "device_bytes", "elapsed_s"])
        w.writeheader()
        w.writerows(samples)
    plot(samples, out / "memory_soak.png", args.settle)
    print(f"{n_frames} frames in {wall:.0f} s ({n_frames / wall:.1f} fps), {lost} lost")
    first, last = samples[0], samples[-1]
    if args.data is not None:
        print(f"device memory {first['device_bytes'] / MIB:.1f} -> {last['device_bytes'] / MIB:.1f} MiB, "
              f"host RSS {first['rss_bytes'] / MIB:.0f} -> {last['rss_bytes'] / MIB:.0f} MiB over {n_frames} frames")
        ok = True
    else:
        ok, text = verdict(samples, args.settle, args.max_rss_growth)
        print(text)
    print(f"wrote {out / 'memory_soak.csv'} and {out / 'memory_soak.png'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
