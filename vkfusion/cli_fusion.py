"""Arguments shared by every command that fuses a sequence (run, demo, view, ar)."""
from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from typing import Any, Sequence

from .errors import DataError
from .io.mesh import MESH_FORMATS
from .loaders.detect import FORMATS
from .config import (DEFAULT_MAP_BUDGET_CAP_MB, DEFAULT_MAP_BUDGET_SHARE, DEFAULT_VOXEL_SIZE_M,
                     DENSE_DEFAULT_RESOLUTION, DENSE_DEFAULT_SIZE_M, MAPS, MIN_TRUNCATION_M, TRUNCATION_VOXELS,
                     FusionConfig, dense_geometry)

OUTPUT_FAILED_EXIT = 3  # exit status of a run some of whose outputs could not be written (the others were)
POOR_RESULT_EXIT = 4  # a finished run whose result is not usable: most frames lost, or an empty mesh
BAD_FRAME_EXIT = 5  # a run stopped at an unreadable frame by --on-bad-frame stop (what was fused written)
SIGNAL_EXIT_BASE = 128  # a run stopped by a signal exits 128 + its number: 130 SIGINT, 143 SIGTERM
RUN_EXIT_STATUS = (f"exit status: 0 everything written and the result usable; {OUTPUT_FAILED_EXIT} fused, but an "
                   f"output could not be written (a full disk, host memory, a mesh over the device's buffer limit; "
                   f"also when interrupted): one 'vkfusion: error:' line each naming the file and the cause, also in "
                   f"summary.json warnings, the other outputs written; {POOR_RESULT_EXIT} everything written, but "
                   f"most frames were lost or the mesh is empty (summary.json poor_result); {BAD_FRAME_EXIT} stopped "
                   f"at an unreadable frame (--on-bad-frame stop), what was fused written; 130 / 143 stopped by "
                   f"SIGINT / SIGTERM, what was fused written; 2 bad input, options or output folder, nothing "
                   f"written; 1 a device (Vulkan) error")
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
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="FusionConfig fields from a TOML file (`vkfusion config` writes the defaults as one); "
                        "flags override it (default: none)")
    p.add_argument("--map", choices=MAPS, default=None,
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
    p.add_argument("--tracking", choices=("model", "frame"), default=None,
                   help=f"frame-to-model or frame-to-frame ICP (default {d.tracking})")
    p.add_argument("--on-bad-frame", choices=("skip", "stop"), default="skip",
                   help="what to do with an unreadable frame (default skip)")
    p.add_argument("--format", choices=FORMATS, default=None,
                   help="read DATA as this format (default: detected from the folder's files and names)")


def file_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The FusionConfig fields of --config FILE ({} without one), read once; sets args.map to the
    file's map when --map is not given, and to the default when neither says."""
    if not hasattr(args, "_file_fields"):
        from .config_file import load_config

        args._file_fields = load_config(args.config) if getattr(args, "config", None) else {}
        if args.map is None:
            args.map = args._file_fields.get("map", DEFAULTS.map)
    return args._file_fields


def map_fields(args: argparse.Namespace) -> dict[str, Any]:
    """FusionConfig fields of the map flags; ValueError naming the flags when they do not fit together."""
    file_fields(args)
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
            raise ValueError(f"{', '.join(given)} appl{'y' if len(given) > 1 else 'ies'} to --map dense only: "
                             f"the sparse map has no box "
                             f"(it grows wherever depth is observed); drop {'them' if len(given) > 1 else 'it'} "
                             f"or add --map dense")
        return fields
    size, res = args.volume_size, args.resolution
    if size is not None and res is None and args.voxel_size is None and len(set(size)) > 1:
        raise ValueError(f"--volume-size {','.join(f'{v:g}' for v in size)} is not a cube: give --voxel-size too "
                         f"(the resolution follows) or --resolution X,Y,Z")
    fields.update(volume_resolution=res, volume_size_m=size, volume_origin_m=args.volume_origin)
    try:
        dense_geometry(res, size, args.voxel_size)
    except ValueError as exc:
        raise ValueError(flag_names(str(exc).replace("FusionConfig: ", ""))) from None
    return fields


def config_from_args(args: argparse.Namespace, **overrides: Any) -> FusionConfig:
    """FusionConfig from --config FILE, overridden by the fusion flags given, then by `overrides`
    (ValueError on inconsistent values, naming the flags)."""
    fields = {k: v for k, v in map_fields(args).items() if v is not None}
    if args.truncation is not None:
        fields["truncation_m"] = args.truncation
    if args.depth_max is not None:
        fields["depth_max_m"] = args.depth_max
    if args.no_color:
        fields["color"] = False
    if args.tracking is not None:
        fields["tracking"] = args.tracking
    try:
        return FusionConfig(**{**file_fields(args), **fields, **overrides})
    except (ValueError, TypeError) as exc:
        where = f" (with --config {args.config})" if getattr(args, "config", None) else ""
        raise ValueError(flag_names(str(exc).replace("FusionConfig: ", "")) + where) from None


FIELD_FLAGS = {"voxel_size_m": "--voxel-size", "truncation_m": "--truncation", "depth_max_m": "--depth-max",
               "map_budget_mb": "--map-budget", "volume_resolution": "--resolution", "volume_size_m": "--volume-size"}


def flag_names(message: str) -> str:
    """A FusionConfig message with its field names written as the flags that set them."""
    for name, flag in FIELD_FLAGS.items():
        message = re.sub(rf"\b{name}\b", flag, message)
    return message


def open_loader(data: str, args: argparse.Namespace):
    """The DataLoader for DATA with the selection flags applied."""
    from . import loaders

    options: dict[str, Any] = {"stride": args.stride, "start": args.start, "on_bad_frame": args.on_bad_frame}
    if getattr(args, "format", None) is not None:
        options["format"] = args.format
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


def setup_line(loader) -> str:
    """What was detected, in one line: data, format, frames, intrinsics (and where from), depth scale."""
    from .run import describe_data

    d, k = describe_data(loader), loader.intrinsics
    try:
        count = f", {plural(len(loader), 'frame')}"
    except TypeError:
        count = ""
    return (f"{d['data']}: format {d['format']}{count}; intrinsics {k.width}x{k.height} fx={k.fx:g} fy={k.fy:g} "
            f"cx={k.cx:g} cy={k.cy:g} (from {loader.intrinsics_source}); depth scale {d['depth_scale']:g} per metre")


def print_setup(args: argparse.Namespace, loader, config: FusionConfig) -> None:
    """What was detected and will be used, as one line on stdout; with -v/--verbose also the
    configuration, one `vkfusion: config:` line per field on stderr."""
    print(setup_line(loader), flush=True)
    if getattr(args, "verbose", False):
        for key, value in _flat(config.to_dict()):
            print(f"vkfusion: config: {key} = {value}", file=sys.stderr)


RUN_OUTPUT_NAMES = ("mesh.ply", "mesh.obj", "mesh.glb", "points.ply", "render.png", "trajectory.txt", "summary.json")


def check_output_files(args: argparse.Namespace) -> None:
    """Before the run: --save-map and --log can be written where they are asked for (their folder
    exists and is writable, they are not folders, not one of the run's own outputs in --out, and
    --save-map replaces nothing but a saved map); ValueError naming the flag otherwise."""
    import os

    from .io.map_file import read_map_file

    out = Path(args.out).resolve()
    for flag, path in (("--save-map", args.save_map), ("--log", args.log)):
        if path is None:
            continue
        path = Path(path)
        folder = path.resolve().parent
        if path.is_dir():
            raise ValueError(f"{flag} {path}: is a folder; give a file name")
        if folder == out and path.name in RUN_OUTPUT_NAMES:
            raise ValueError(f"{flag} {path}: the run writes its own {path.name} there; give another name")
        if folder != out and not folder.is_dir():
            raise ValueError(f"{flag} {path}: no folder {folder}")
        if folder.is_dir() and not os.access(folder, os.W_OK):
            raise ValueError(f"{flag} {path}: the folder {folder} is not writable")
    if args.save_map is not None and Path(args.save_map).exists():
        try:
            read_map_file(args.save_map, arrays=False)
        except DataError:
            raise ValueError(f"--save-map {args.save_map}: the file exists and is not a saved vkfusion map; "
                             f"it is not replaced (give another name)") from None


def _cmd_run(args: argparse.Namespace) -> int:
    from .run import OutputChoices, run_sequence

    check_output_files(args)
    config = config_from_args(args, **saved_map_fields(args))
    with open_loader(args.data, args) as loader:
        print_setup(args, loader, config)
        choices = OutputChoices(mesh_format=None if args.no_mesh else args.mesh_format,
                                point_cloud=args.point_cloud, picture=not args.no_picture, frame_log=args.log)
        result = run_sequence(loader, config, args.out, device=args.device, load_map=args.load_map,
                              save_map=args.save_map, all_poses=args.all_poses, known_poses=args.poses,
                              choices=choices)
    s = result.summary
    print(run_report(s))
    no_color = s["config"]["color"] and s["color_frames"] == 0
    why = " (no vertex colours: no frame had registered colour)" if no_color else ""
    shown = [("mesh", result.mesh_path, why), ("trajectory", result.trajectory_path, ""),
             ("summary", result.summary_path, ""), ("points", result.out_dir / "points.ply", ""),
             ("picture", result.out_dir / "render.png", ""), ("frame log", args.log, ""),
             ("map", args.save_map, "")]
    for label, path, note in shown:
        if path is not None and (path.name in s["outputs"] or path == result.summary_path):
            print(f"{label}: {path}{note}" if path.exists() else f"{label}: not written")
    for line in result.failed_outputs:
        print(f"vkfusion: error: {line}", file=sys.stderr)
    if s["stopped_at_bad_frame"]:
        print(f"vkfusion: error: {s['stopped_at_bad_frame']} (--on-bad-frame stop): stopped after "
              f"{plural(s['frames'], 'frame')}; what was fused is written", file=sys.stderr)
    return run_exit_status(s, result.failed_outputs)


def plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def run_report(s: dict[str, Any]) -> str:
    """The one line `run` prints: frames, tracking, speed, ATE over the frames it covers, and why
    the run stopped early or its result is poor."""
    degenerate = f", {s['degenerate']} of them degenerate" if s.get("degenerate") else ""
    uncertain = f", {s['uncertain']} uncertain" if s.get("uncertain") else ""
    line = (f"fused {plural(s['frames'], 'frame')} ({s['tracked']} tracked{degenerate}, {s['lost']} lost, "
            f"{s['skipped']} skipped{uncertain}) at {s['fps']:.2f} fps")
    if s.get("loops_closed"):
        line += f", {plural(len(s['loops_closed']), 'loop')} closed"
    if s.get("ate_rmse_m") is not None:
        line += f", ATE RMSE {s['ate_rmse_m'] * 100:.2f} cm over {s['ate_frames']} of {plural(s['frames'], 'frame')}"
    if s["interrupted"]:
        line += f"; interrupted by {s['interrupted_by']}"
    if s.get("stopped_at_bad_frame"):
        line += "; stopped at an unreadable frame (--on-bad-frame stop)"
    if s.get("poor_result"):
        line += f"; poor result: {', '.join(s['poor_result'])}"
    return line


def run_exit_status(s: dict[str, Any], failed_outputs: list[str]) -> int:
    """RUN_EXIT_STATUS of a finished `run` from its summary."""
    import signal

    if failed_outputs:
        return OUTPUT_FAILED_EXIT
    if s["interrupted"]:
        return SIGNAL_EXIT_BASE + int(signal.Signals[s["interrupted_by"]])
    if s.get("stopped_at_bad_frame"):
        return BAD_FRAME_EXIT
    return POOR_RESULT_EXIT if s.get("poor_result") else 0


def saved_map_fields(args: argparse.Namespace) -> dict[str, Any]:
    """With --load-map: the FusionConfig fields the saved map fixes (voxel size, truncation, weight
    cap); ValueError when the file is not a saved map or a flag asks for other values."""
    if args.load_map is None:
        return {}
    from .io.map_file import read_map_file

    file_fields(args)
    if args.map != "sparse":
        raise ValueError("--load-map needs the sparse map")
    f = read_map_file(args.load_map, arrays=False)
    if "map" not in f or str(f["map"]) != "sparse":
        raise DataError(args.load_map, "holds a dense map; --load-map goes on from a sparse one")
    saved = {"voxel_size_m": float(f["voxel_size_m"]), "truncation_m": float(f["truncation_m"]),
             "max_weight": float(f["max_weight"])}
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
    p.add_argument("--poses", default=None, metavar="gt|FILE",
                   help="fuse with known poses instead of tracking: 'gt' the data set's ground truth, or a "
                        "trajectory file (TUM, .log, 4x4 per line), a frame taking the pose stamped within 0.02 s "
                        "(default: track)")
    p.add_argument("--mesh-format", choices=MESH_FORMATS, default="ply",
                   help="mesh.ply (binary, streamed: any size), mesh.obj or mesh.glb (held in memory) "
                        "(default ply)")
    p.add_argument("--no-mesh", action="store_true", help="write no mesh (default: write one)")
    p.add_argument("--point-cloud", action="store_true",
                   help="also write points.ply: the surface points with normals and colour (default: not)")
    p.add_argument("--no-picture", action="store_true",
                   help="write no render.png, the picture of the map from above and behind the first camera "
                        "(default: write it)")
    p.add_argument("--log", type=Path, default=None, metavar="FILE",
                   help="also write a CSV with one row per frame: state, reason, ICP health, ms per stage "
                        "(default: not written)")
    p.add_argument("--all-poses", action="store_true",
                   help="write every frame's pose to trajectory.txt, a lost frame with the last good pose "
                        "(default: the tracked frames only; summary.json lists the lost ones)")
    p.add_argument("--load-map", type=Path, default=None, metavar="FILE",
                   help="start from a map written by --save-map (its voxel size, truncation and weight cap) and "
                        "track on from its last pose (default: start with an empty map)")
    add_fusion_arguments(p)
    p.set_defaults(func=_cmd_run)


def _cmd_demo(args: argparse.Namespace) -> int:
    import json

    from .demo import demo_loader, run_demo

    loader = demo_loader(args.frames)
    print(setup_line(loader), flush=True)
    paths = run_demo(args.out, device=args.device, loader=loader)
    print(run_report(json.loads(paths["summary"].read_text())))
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


def add_demo_parser(sub) -> None:
    p = sub.add_parser("demo", help="fuse the built-in synthetic scene and render a picture of the mesh")
    p.add_argument("--out", type=Path, default=Path("vkfusion-demo"), help="output folder (default ./vkfusion-demo)")
    p.add_argument("--frames", type=int, default=60, help="number of synthetic frames (default 60)")
    p.add_argument("--device", default=None, help=DEVICE_HELP)
    p.set_defaults(func=_cmd_demo)
