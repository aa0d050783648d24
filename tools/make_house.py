"""Write the synthetic house walk (`vkfusion.synthetic.house`, issue #22) as a TUM RGB-D folder.

    python tools/make_house.py --out /tmp/house640 [--frames 1800] [--first K] [--width 640 --height 480]
        [--layout ring] [--seed 0] [--reverse] [--jobs 2] [--clean] [--resume] [--true-mesh [--mesh-spacing 0.01]]

What `vkfusion run DIR` reads as TUM (vkfusion.loaders.tum): rgb/T.png (8-bit RGB), depth/T.png
(16-bit, 5000 units per metre, 0 = invalid), rgb.txt and depth.txt (`T rgb/T.png` lines),
groundtruth.txt (`T tx ty tz qx qy qz qw`, camera-to-world in the house's scene frame: z up,
floor z = 0; `vkfusion eval` aligns SE(3), so that frame scores as is), T = frame / 30 s, and
house.json (`house.HOUSE_INFO_FILE`: layout, seed, reverse, frames), which tools/house_eval.py reads.
--layout picks the floor plan (`house.LAYOUTS`: ring, the default, or hall).

--frames is the whole walk's length (round the house once and 3 m on past the start, REVISIT_M);
--first K writes only its first K frames. Depth is the Kinect-like HOUSE_NOISE (0.4-5 m), or
exact with --clean (still nothing beyond 5 m). Each image is written under a temporary name and
renamed, so --resume (same options again) keeps what an interrupted run wrote and renders the rest.

The TUM loader takes TUM's default camera (fx = fy = 525, cx = 319.5, cy = 239.5, 640x480), which is
the house camera at 640x480. At other sizes pass `--intrinsics` with what intrinsics.txt holds
(fx,fy,cx,cy: 525 * width / 640 and the image centre); the tool prints the command.

--true-mesh writes true_mesh.ply, the house's surface in the scene frame (marching cubes at
--mesh-spacing; at 1 cm: 13 M faces, a 327 MB file, 3-4 min of one core and 5 GB; see
`house.house_true_mesh`). A run's mesh is in its first camera's frame: map it into the scene
with groundtruth.txt's first pose.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

DEPTH_SCALE = 5000.0
_SEQ = None
_OUT = None


def _stamp(index: int, fps: float) -> str:
    return f"{index / fps:.6f}"


def _init(out: str, width: int, height: int, frames: int, seed: int, clean: bool, reverse: bool,
          layout: str) -> None:
    global _SEQ, _OUT
    from vkfusion.synthetic.house import house_sequence

    _SEQ = house_sequence(width, height, frames, seed, **({"noise": None} if clean else {}), reverse=reverse,
                          layout=layout)
    _OUT = Path(out)


def _write(index: int) -> int:
    depth_m, color, _, _ = _SEQ.frame(index)
    raw = np.round(depth_m.astype(np.float64) * DEPTH_SCALE).clip(0, 65535).astype(np.uint16)
    name = f"{_stamp(index, _SEQ.fps)}.png"
    for sub, image in (("depth", raw), ("rgb", color)):
        tmp = _OUT / sub / f".{name}.{os.getpid()}.tmp.png"
        Image.fromarray(image).save(tmp)
        os.replace(tmp, _OUT / sub / name)
    return index


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="output folder (created)")
    ap.add_argument("--frames", type=int, default=1800, help="frames of the whole walk (default 1800: 60 s)")
    ap.add_argument("--first", type=int, default=None, help="write only the first K frames (default all)")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--seed", type=int, default=0, help="hand shake and noise seed (default 0)")
    ap.add_argument("--jobs", type=int, default=2, help="rendering processes, at most 2 (default 2)")
    ap.add_argument("--reverse", action="store_true", help="walk the loop the other way round")
    from vkfusion.synthetic.house import DEFAULT_LAYOUT, LAYOUTS

    ap.add_argument("--layout", default=DEFAULT_LAYOUT,
                    help=f"floor plan: {', '.join(LAYOUTS)} (default {DEFAULT_LAYOUT})")
    ap.add_argument("--clean", action="store_true", help="exact depth (no sensor noise), still 0 beyond 5 m")
    ap.add_argument("--resume", action="store_true", help="keep frames already written (same options)")
    ap.add_argument("--true-mesh", action="store_true", help="also write true_mesh.ply (scene frame)")
    ap.add_argument("--mesh-spacing", type=float, default=0.01, help="true mesh spacing in metres (default 0.01)")
    args = ap.parse_args(argv)
    if not 1 <= args.jobs <= 2:
        ap.error("--jobs must be 1 or 2")
    from vkfusion.io.trajectory import write_tum
    from vkfusion.synthetic.house import HOUSE_INFO_FILE, house_sequence, house_true_mesh

    if args.layout not in LAYOUTS:
        ap.error(f"--layout must be one of {', '.join(LAYOUTS)}")
    start = time.perf_counter()
    seq = house_sequence(args.width, args.height, args.frames, args.seed, reverse=args.reverse, layout=args.layout)
    count = args.frames if args.first is None else max(1, min(args.first, args.frames))
    out = args.out
    for sub in ("rgb", "depth"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    stamps = [_stamp(i, seq.fps) for i in range(count)]
    todo = [i for i, t in enumerate(stamps)
            if not (args.resume and (out / "depth" / f"{t}.png").is_file() and (out / "rgb" / f"{t}.png").is_file())]
    init = (str(out), args.width, args.height, args.frames, args.seed, args.clean, args.reverse, args.layout)
    if todo:
        with multiprocessing.get_context("fork").Pool(args.jobs, initializer=_init, initargs=init) as pool:
            for done, _ in enumerate(pool.imap_unordered(_write, todo, chunksize=4), start=1):
                if done % 100 == 0 or done == len(todo):
                    rate = done / (time.perf_counter() - start)
                    print(f"{done}/{len(todo)} frames, {rate:.2f} frames/s", file=sys.stderr, flush=True)
    for sub in ("rgb", "depth"):
        lines = "".join(f"{t} {sub}/{t}.png\n" for t in stamps)
        (out / f"{sub}.txt").write_text(f"# {sub} images of the vkfusion synthetic house\n# timestamp filename\n{lines}")
    write_tum(out / "groundtruth.txt", np.arange(count) / seq.fps, seq.poses[:count])
    info = {"layout": args.layout, "seed": args.seed, "reverse": args.reverse, "frames": args.frames}
    (out / HOUSE_INFO_FILE).write_text(json.dumps(info, indent=1) + "\n")
    k = seq.intrinsics
    intrinsics = f"{k.fx:g},{k.fy:g},{k.cx:g},{k.cy:g}"
    (out / "intrinsics.txt").write_text(f"# fx,fy,cx,cy for {k.width}x{k.height} (vkfusion run --intrinsics)\n"
                                        f"{intrinsics}\n")
    render_s = time.perf_counter() - start
    rate = f" ({render_s / len(todo):.2f} s per frame, {args.jobs} processes)" if todo else ""
    kept = f", kept {count - len(todo)}" if args.resume else ""
    print(f"wrote {len(todo)} frames {k.width}x{k.height} to {out} in {render_s:.0f} s{rate}{kept}")
    if args.true_mesh:
        from vkfusion.io.mesh import save_mesh

        t = time.perf_counter()
        mesh = house_true_mesh(args.mesh_spacing, args.layout)
        save_mesh(mesh, out / "true_mesh.ply")
        print(f"wrote true_mesh.ply ({len(mesh.faces)} faces at {args.mesh_spacing * 1000:g} mm) "
              f"in {time.perf_counter() - t:.0f} s")
    default = (k.width, k.height) == (640, 480)
    print(f"run: vkfusion run {out} --out OUT --depth-max 5" + ("" if default else f" --intrinsics {intrinsics}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
