"""Arguments shared by every command that fuses a sequence (run, demo, view, ar)."""
from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from typing import Any, Sequence

from .config import (DEFAULT_MAP_BUDGET_CAP_MB, DEFAULT_MAP_BUDGET_SHARE, DEFAULT_VOXEL_SIZE_M,
                     DENSE_DEFAULT_RESOLUTION, DENSE_DEFAULT_SIZE_M, MAPS, MIN_TRUNCATION_M, TRUNCATION_VOXELS,
                     FusionConfig, dense_geometry)

INTERRUPTED_EXIT = 130  # exit status of a run stopped by SIGINT/SIGTERM (outputs written)
OUTPUT_FAILED_EXIT = 3  # exit status of a run some of whose outputs could not be written (the others were)
RUN_EXIT_STATUS = (f"exit status: 0 everything written; {OUTPUT_FAILED_EXIT} fused, but an output could not be "
                   f"written (a full disk, host memory, a mesh over the device's buffer limit; also when "
                   f"interrupted): one 'vkfusion: error:' line each naming the file and the cause, also in "
                   f"summary.json warnings, the other outputs written; {INTERRUPTED_EXIT} stopped by SIGINT/SIGTERM, "
                   f"what was fused written; 2 bad input, options or output folder, nothing written; 1 a device "
                   f"(Vulkan) error")
DEFAULTS = FusionConfig()
DEVICE_HELP = "Vulkan device index or name substring (default: VKFUSION_DEVICE, else the best device)"


def counting(minimum: int):
    """argparse type: an integer >= minimum (argparse names the flag in its error)."""
    what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    return parse


def add_verbose_argument(p: argparse.ArgumentParser) -> None:
    """-v/--verbose after the subcommand too (SUPPRESS keeps `vkfusion -v run` working)."""
    p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="print the detected format, intrinsics, depth scale and configuration")


def _numbers(text: str, kind: type, name: str, counts=(1, 3), form: str = "a number or X,Y,Z") -> tuple:
    try:
        values = tuple(kind(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be {form}, got {text!r}") from None
    if len(values) not in counts:
        raise argparse.ArgumentTypeError(f"{name} must be {form}, got {text!r}")
    return values * 3 if len(values) == 1 else values


def _resolution(text: str) -> tuple:
    return _numbers(text, int, "--resolution")


def _size(text: str) -> tuple:
    return _numbers(text, float, "--volume-size")


def _origin(text: str) -> tuple:
    return _numbers(text, float, "--volume-origin", (3,), "X,Y,Z metres")


def _intrinsics(text: str) -> tuple:
    return _numbers(text, float, "--intrinsics", (4,), "fx,fy,cx,cy")


# Flags whose values may start with a minus sign ("--volume-origin -2,-1.5,0"): argparse would take
# such a value for an option, so normalise_argv joins it to its flag.
NUMBER_LIST_FLAGS = ("--volume-origin", "--volume-size", "--intrinsics", "--resolution")
DENSE_FLAGS = (("resolution", "--resolution"), ("volume_size", "--volume-size"), ("volume_origin", "--volume-origin"))


def normalise_argv(argv: Sequence[str]) -> list[str]:
    """argv with `FLAG -1,2,3` written as `FLAG=-1,2,3` for the NUMBER_LIST_FLAGS."""
    out: list[str] = []
    args = list(argv)
    i = 0
    while i < len(args):
        a = args[i]
        if a in NUMBER_LIST_FLAGS and i + 1 < len(args) and re.fullmatch(r"-[\d.][\d.,eE+-]*", args[i + 1]):
            out.append(f"{a}={args[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def add_fusion_arguments(p: argparse.ArgumentParser) -> None:
    """Data selection and fusion flags (the `vkfusion run` set); defaults come from FusionConfig."""
    d = DEFAULTS
    add_verbose_argument(p)
    p.add_argument("--frames", type=counting(1), default=None, help="fuse at most N frames (default: all)")
    p.add_argument("--stride", type=counting(1), default=1, help="use every K-th frame (default 1)")
    p.add_argument("--start", type=counting(0), default=0, help="first frame index (default 0)")
    p.add_argument("--map", choices=MAPS, default=d.map,
                   help=f"'sparse': voxel blocks allocated wherever depth is observed, no box to size; "
                        f"'dense': a fixed box of voxels (default {d.map})")
    p.add_argument("--voxel-size", type=float, default=None,
                   help=f"voxel edge in metres (default {DEFAULT_VOXEL_SIZE_M} for the sparse map; dense: "
                        f"--volume-size / --resolution)")
    g = p.add_argument_group("dense map (--map dense) only")
    g.add_argument("--resolution", type=_resolution, default=None,
                   help=f"voxels per axis: R or X,Y,Z (default {DENSE_DEFAULT_RESOLUTION}, or --volume-size / "
                        f"--voxel-size)")
    g.add_argument("--volume-size", type=_size, default=None,
                   help=f"box edge in metres: M or X,Y,Z (default {DENSE_DEFAULT_SIZE_M:g} m, or --resolution x "
                        f"--voxel-size)")
    g.add_argument("--volume-origin", type=_origin, default=None,
                   help="world position (first-camera frame, metres) of the box corner X,Y,Z (default: the box "
                        "centred on the first camera's optical axis, its near face at the camera)")
    p.add_argument("--map-budget", type=float, default=None, metavar="MB",
                   help=f"sparse map: the most device memory (MiB) the map may hold; blocks out of view move to "
                        f"host memory and back (default: {DEFAULT_MAP_BUDGET_SHARE:g} of the device's device-local "
                        f"memory, at most {DEFAULT_MAP_BUDGET_CAP_MB} MiB; the map also holds at most 4 pages of "
                        f"one storage buffer each, which a warning names when it binds)")
    p.add_argument("--truncation", type=float, default=None,
                   help=f"TSDF truncation in metres (default {TRUNCATION_VOXELS:g} voxels, at least "
                        f"{MIN_TRUNCATION_M * 100:g} cm)")
    p.add_argument("--depth-max", type=float, default=None,
                   help=f"ignore depth beyond M metres (default {d.depth_max_m:g})")
    p.add_argument("--depth-scale", type=float, default=None,
                   help="raw depth units per metre (default: the data set's, e.g. 5000 for TUM)")
    p.add_argument("--intrinsics", type=_intrinsics, default=None, help="fx,fy,cx,cy (default: the data set's)")
    p.add_argument("--no-color", action="store_true",
                   help="do not integrate colour (default: integrate it when frames carry registered colour)")
    p.add_argument("--device", default=None, help=DEVICE_HELP)
    p.add_argument("--tracking", choices=("model", "frame"), default=d.tracking,
                   help=f"frame-to-model or frame-to-frame ICP (default {d.tracking})")
    p.add_argument("--on-bad-frame", choices=("skip", "stop"), default="skip",
                   help="what to do with an unreadable frame (default skip)")


def map_fields(args: argparse.Namespace) -> dict[str, Any]:
    """FusionConfig fields of the map flags; ValueError naming the flags when they do not fit together."""
    if args.voxel_size is not None and not (args.voxel_size > 0 and math.isfinite(args.voxel_size)):
        raise ValueError(f"--voxel-size must be a positive number of metres, got {args.voxel_size}")
    given = [flag for name, flag in DENSE_FLAGS if getattr(args, name) is not None]
    fields: dict[str, Any] = {"map": args.map, "voxel_size_m": args.voxel_size}
    budget = getattr(args, "map_budget", None)
    if budget is not None:
        if args.map == "dense":
            raise ValueError("--map-budget applies to the sparse map only: the dense box holds what its size says")
        if not (budget > 0 and math.isfinite(budget)):
            raise ValueError(f"--map-budget must be a positive number of MiB, got {budget}")
        fields["map_budget_mb"] = budget
    if args.map != "dense":
        if given:
            raise ValueError(f"{', '.join(given)} apply to --map dense only: the sparse map has no box "
                             f"(it grows wherever depth is observed); drop them or add --map dense")
        return fields
    size, res = args.volume_size, args.resolution
    if size is not None and res is None and args.voxel_size is None and len(set(size)) > 1:
        raise ValueError(f"--volume-size {','.join(f'{v:g}' for v in size)} is not a cube: give --voxel-size too "
                         f"(the resolution follows) or --resolution X,Y,Z")
    fields.update(volume_resolution=res, volume_size_m=size, volume_origin_m=args.volume_origin)
    try:
        dense_geometry(res, size, args.voxel_size)
    except ValueError as exc:
        message = str(exc).replace("FusionConfig: ", "").replace("volume_resolution", "--resolution")
        message = message.replace("volume_size_m", "--volume-size").replace("voxel_size_m", "--voxel-size")
        raise ValueError(message) from None
    return fields


def config_from_args(args: argparse.Namespace, **overrides: Any) -> FusionConfig:
    """FusionConfig from the fusion flags (ValueError on inconsistent values)."""
    fields: dict[str, Any] = map_fields(args)
    if args.truncation is not None:
        fields["truncation_m"] = args.truncation
    if args.depth_max is not None:
        fields["depth_max_m"] = args.depth_max
    fields["color"] = not args.no_color
    fields["tracking"] = args.tracking
    fields.update(overrides)
    return FusionConfig(**fields)


def open_loader(data: str, args: argparse.Namespace):
    """The DataLoader for DATA with the selection flags applied."""
    from . import loaders

    options: dict[str, Any] = {"stride": args.stride, "start": args.start, "on_bad_frame": args.on_bad_frame}
    if args.frames is not None:
        options["max_frames"] = args.frames
    if args.depth_scale is not None:
        options["depth_scale"] = args.depth_scale
    if args.intrinsics is not None:
        options["intrinsics"] = args.intrinsics
    return loaders.open(data, **options)


def _flat(d: dict, prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for key, value in d.items():
        out += _flat(value, f"{prefix}{key}.") if isinstance(value, dict) else [(prefix + key, value)]
    return out


def print_setup(args: argparse.Namespace, loader, config: FusionConfig) -> None:
    """With -v/--verbose: what was detected and will be used, one `vkfusion:` line each on stderr."""
    if not getattr(args, "verbose", False):
        return
    from .run import describe_data

    d, k = describe_data(loader), loader.intrinsics
    try:
        count = f", {len(loader)} frames selected"
    except TypeError:
        count = ""
    lines = [f"data: {d['data']} (format {d['format']}{count})",
             f"intrinsics: {k.width}x{k.height} fx={k.fx:g} fy={k.fy:g} cx={k.cx:g} cy={k.cy:g} "
             f"(from {loader.intrinsics_source})",
             f"depth scale: {d['depth_scale']:g} raw units per metre",
             *(f"config: {key} = {value}" for key, value in _flat(config.to_dict()))]
    for line in lines:
        print(f"vkfusion: {line}", file=sys.stderr)


def _cmd_run(args: argparse.Namespace) -> int:
    from .run import run_sequence

    config = config_from_args(args, **saved_map_fields(args))
    with open_loader(args.data, args) as loader:
        print_setup(args, loader, config)
        result = run_sequence(loader, config, args.out, device=args.device, load_map=args.load_map,
                              save_map=args.save_map)
    s = result.summary
    ate = f", ATE RMSE {s['ate_rmse_m'] * 100:.2f} cm" if s.get("ate_rmse_m") is not None else ""
    interrupted = " (interrupted)" if s["interrupted"] else ""
    print(f"fused {s['frames']} frames{interrupted} ({s['tracked']} tracked, {s['lost']} lost, {s['skipped']} "
          f"skipped) at {s['fps']:.2f} fps{ate}")
    no_color = s["config"]["color"] and s["color_frames"] == 0
    why = " (no vertex colours: no frame had registered colour)" if no_color else ""
    for label, path, note in (("mesh", result.mesh_path, why), ("trajectory", result.trajectory_path, ""),
                              ("summary", result.summary_path, "")):
        print(f"{label}: {path}{note}" if path.exists() else f"{label}: not written")
    for line in result.failed_outputs:
        print(f"vkfusion: error: {line}", file=sys.stderr)
    if result.failed_outputs:
        return OUTPUT_FAILED_EXIT
    return INTERRUPTED_EXIT if s["interrupted"] else 0


def saved_map_fields(args: argparse.Namespace) -> dict[str, Any]:
    """With --load-map: the FusionConfig fields the saved map fixes (voxel size, truncation, weight
    cap); ValueError when the file is not a saved map or a flag asks for other values."""
    if args.load_map is None:
        return {}
    import numpy as np

    if args.map != "sparse":
        raise ValueError("--load-map needs the sparse map")
    try:
        with np.load(args.load_map) as f:
            saved = {"voxel_size_m": float(f["voxel_size_m"]), "truncation_m": float(f["truncation_m"]),
                     "max_weight": float(f["max_weight"])}
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"--load-map {args.load_map}: not a saved vkfusion map ({exc})") from None
    for flag, name in (("voxel_size", "voxel_size_m"), ("truncation", "truncation_m")):
        given = getattr(args, flag)
        if given is not None and not math.isclose(given, saved[name], rel_tol=1e-6):
            raise ValueError(f"--{flag.replace('_', '-')} {given:g} differs from the loaded map's {saved[name]:g}")
    return saved


def add_run_parser(sub) -> None:
    p = sub.add_parser("run", help="fuse a sequence; write mesh.ply, trajectory.txt and summary.json",
                       epilog=RUN_EXIT_STATUS)
    p.add_argument("data", help="data set folder, recording (.bag/.db3), 'synthetic[:k=v,...]' or 'realsense'")
    p.add_argument("--out", required=True, type=Path, help="output folder (created; required)")
    p.add_argument("--save-map", type=Path, default=None, metavar="FILE",
                   help="also write the whole map (device and host blocks, colour, configuration, last pose) to "
                        "FILE (.npz), to go on later with --load-map or to re-mesh (default: not written)")
    p.add_argument("--load-map", type=Path, default=None, metavar="FILE",
                   help="start from a map written by --save-map (its voxel size, truncation and weight cap) and "
                        "track on from its last pose (default: start with an empty map)")
    add_fusion_arguments(p)
    p.set_defaults(func=_cmd_run)


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    paths = run_demo(args.out, frames=args.frames, device=args.device)
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


def add_demo_parser(sub) -> None:
    p = sub.add_parser("demo", help="fuse the built-in synthetic scene and render a picture of the mesh")
    p.add_argument("--out", type=Path, default=Path("vkfusion-demo"), help="output folder (default ./vkfusion-demo)")
    p.add_argument("--frames", type=int, default=60, help="number of synthetic frames (default 60)")
    p.add_argument("--device", default=None, help=DEVICE_HELP)
    p.set_defaults(func=_cmd_demo)
