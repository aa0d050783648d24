"""The `vkfusion` command line: devices, config, run, demo, eval, view and ar.

Bad input (a missing folder, a malformed file, an invalid option) ends the command with one line
on stderr naming the file and the problem, and exit status 2.
"""
from __future__ import annotations

import argparse
import logging
import sys
import warnings
from typing import Optional, Sequence

from . import __version__
from .cli_fusion import DEVICE_HELP, add_demo_parser, add_fusion_arguments, add_run_parser, normalise_argv
from .errors import error_line


def _mib(n: int) -> str:
    return f"{n / 2**20:.0f} MiB"


def format_devices(infos: list[dict]) -> str:
    """A table of `vkfusion.devices()` output, one device per block."""
    lines = []
    for d in infos:
        mark = "selected" if d["selected"] else f"rejected: {d['rejected_reason']}"
        lim = d["limits"]
        heaps = ", ".join(f"{_mib(h['size_bytes'])}{' (device-local)' if h['device_local'] else ''}" for h in d["heaps"])
        lines += [
            f"[{d['index']}] {d['name']}  ({d['type']}, {mark})",
            f"    driver: {d['driver']} {d['driver_info']}  Vulkan {d['api_version']}",
            f"    maxStorageBufferRange: {lim['max_storage_buffer_range']} bytes ({_mib(lim['max_storage_buffer_range'])})",
            f"    maxComputeWorkGroupSize: {lim['max_compute_work_group_size']}  invocations: "
            f"{lim['max_compute_work_group_invocations']}  count: {lim['max_compute_work_group_count']}",
            f"    subgroup size: {lim['subgroup_size']}  push constants: {lim['max_push_constants_size']} bytes  "
            f"timestamps: {'yes' if d['timestamps'] else 'no'}",
            f"    memory heaps: {heaps}",
        ]
    return "\n".join(lines)


def _cmd_config(args: argparse.Namespace) -> int:
    from .config_file import defaults_toml

    print(defaults_toml(), end="")
    return 0


def _cmd_devices(args: argparse.Namespace) -> int:
    from .engine import devices

    print(format_devices(devices(args.device)))
    return 0


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one stderr line saying where the help is, exit status 2 (subcommand
    parsers are of the same class)."""

    def error(self, message: str):
        self.exit(2, f"vkfusion: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="vkfusion", description="KinectFusion on Vulkan compute shaders")
    parser.add_argument("--version", action="version", version=f"vkfusion {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="log details; for run/view/ar print the detected format, intrinsics, depth scale and "
                             "configuration (also accepted after the subcommand)")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("devices", help="list Vulkan devices, the selected one and why others were rejected")
    p.add_argument("--device", default=None, help=DEVICE_HELP)
    p.set_defaults(func=_cmd_devices)
    p = sub.add_parser("config", help="print FusionConfig's defaults as a TOML file for --config")
    p.set_defaults(func=_cmd_config)
    add_run_parser(sub)
    add_demo_parser(sub)
    from .cli_view import add_view_parsers

    add_view_parsers(sub)
    from .eval.cli import add_parser as add_eval_parser

    add_eval_parser(sub)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> str:
    return f"vkfusion: warning: {message}\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(normalise_argv(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="vkfusion: %(message)s")
    warnings.formatwarning = _one_line_warning
    try:
        return int(args.func(args))
    except (ValueError, OSError, ImportError) as exc:
        print(f"vkfusion: error: {error_line(exc)}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"vkfusion: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("vkfusion: interrupted", file=sys.stderr)
        return 130


__all__ = ["main", "build_parser", "format_devices", "add_fusion_arguments"]
