"""The `vkfusion view` (fusion viewer) and `vkfusion ar` (AR demo) subcommands.

Both take DATA and every fusion flag of `vkfusion run`, open a glfw window (OpenGL 3.3 core) or,
with --headless, draw offscreen through EGL and write frame_NNNNN.png (and view.mp4 with --mp4),
then mesh.ply and trajectory.txt, to --save DIR (default ./vkfusion-view or ./vkfusion-ar). When
no GL context or window can be made they print one line and exit with 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from .cli_fusion import add_fusion_arguments, config_from_args, open_loader, print_setup


def _size(text: str) -> tuple:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WIDTHxHEIGHT, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"--size must be between 16x16 and 4096x4096, got {text!r}")
    return w, h


def _add_output_arguments(p: argparse.ArgumentParser, default_save: str) -> None:
    p.add_argument("data", help="data set folder, recording (.bag/.db3), 'synthetic[:k=v,...]' or 'realsense'")
    p.add_argument("--headless", action="store_true",
                   help="no window: draw offscreen (EGL) into --save: one PNG per frame, then mesh.ply and "
                        "trajectory.txt")
    p.add_argument("--save", type=Path, default=Path(default_save),
                   help=f"headless: folder for the frame PNGs, mesh and trajectory; windowed: where 's' saves "
                        f"mesh + trajectory (default ./{default_save})")
    p.add_argument("--mp4", action="store_true", help="headless: also write view.mp4 (needs opencv-python-headless)")
    add_fusion_arguments(p)


def _run(scene, args: argparse.Namespace) -> int:
    """Run the scene headless or in a window. A SIGINT or SIGTERM stops it after the current
    frame; headless runs and stopped windowed ones then write mesh.ply and trajectory.txt to the
    save folder, and a stopped one exits 128 + the signal's number."""
    import signal

    from .run import StopOnSignal
    from .viewer.gl import GLUnavailable
    from .viewer.scene import save_outputs

    if args.mp4 and not args.headless:
        raise ValueError("--mp4 needs --headless")
    try:
        with StopOnSignal() as stop:
            stopped = lambda: stop.requested is not None  # noqa: E731
            if args.headless:
                from .viewer.headless import run_headless

                run_headless(scene, scene.save_dir, args.mp4, should_stop=stopped)
            else:
                from .viewer.app import run_window

                run_window(scene, should_stop=stopped)
    except GLUnavailable as exc:
        print(f"vkfusion: error: {exc}", file=sys.stderr)
        return 2
    if args.headless or stop.requested:
        saved = save_outputs(scene.worker.fusion, scene.save_dir)["message"]
        stopped_by = f" (interrupted by {stop.requested})" if stop.requested else ""
        print(f"drew {scene.worker.latest().frames_done} frames to {scene.save_dir}{stopped_by}; {saved}")
    return 128 + int(signal.Signals[stop.requested]) if stop.requested else 0


def _gl_packages(command: str) -> None:
    """ImportError naming what to install when moderngl or glfw cannot be imported."""
    for module in ("moderngl", "glfw"):
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ImportError(f"vkfusion {command} needs {module} (a dependency of vkfusion: pip install {module}, "
                              f"or reinstall vkfusion): {exc}") from None


def _cmd_view(args: argparse.Namespace) -> int:
    _gl_packages("view")
    from .viewer import build_viewer

    config = config_from_args(args)
    with open_loader(args.data, args) as loader:
        print_setup(args, loader, config)
        scene = build_viewer(loader, config, args.size, args.mode, args.save, args.device,
                             follow=not args.free)
        return _run(scene, args)


def _cmd_ar(args: argparse.Namespace) -> int:
    _gl_packages("ar")
    from .ar import build_ar

    config = config_from_args(args)
    with open_loader(args.data, args) as loader:
        print_setup(args, loader, config)
        scene = build_ar(loader, config, args.save, args.device, args.place_after, args.balls)
        return _run(scene, args)


def add_view_parsers(sub) -> None:
    """Add the `view` and `ar` subcommands to an argparse subparsers object."""
    p = sub.add_parser("view", help="fusion viewer: model, live depth/colour, trajectory, orbit camera")
    _add_output_arguments(p, "vkfusion-view")
    p.add_argument("--size", type=_size, default=(640, 480), help="model panel WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--mode", choices=("shaded", "normals", "color"), default="shaded",
                   help="initial render mode (default shaded)")
    p.add_argument("--free", action="store_true",
                   help="start with the free orbit camera (default: follow the tracked camera)")
    p.set_defaults(func=_cmd_view)
    p = sub.add_parser("ar", help="AR demo: anchored cube and falling balls occluded by the fused model")
    _add_output_arguments(p, "vkfusion-ar")
    p.add_argument("--place-after", type=int, default=5, help="anchor and drop balls after N frames (default 5)")
    p.add_argument("--balls", type=int, default=200, help="balls per burst (default 200)")
    p.set_defaults(func=_cmd_ar)
