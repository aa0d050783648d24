"""Help shows every default; usage errors are one line in CLI terms; every run says in one line what
was detected, -v adds the configuration."""
from __future__ import annotations

import argparse
import subprocess
import sys

import pytest
from fake_data import tum_folder

from vkfusion.cli import build_parser, main
from vkfusion.config import FusionConfig

def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_flag_but_the_volume_flags_shows_its_default():
    missing = []
    for name, sub in _subparsers(build_parser()).items():
        for action in sub._actions:
            flag = max(action.option_strings, key=len, default=None)
            if flag is None or action.required or action.nargs == 0:
                continue  # positionals, required flags and on/off switches have no default to state
            if "default" not in (action.help or ""):
                missing.append(f"{name} {flag}")
    assert missing == []


def test_defaults_in_help_are_fusion_config_defaults():
    run = _subparsers(build_parser())["run"]
    helps = {max(a.option_strings, key=len): a.help for a in run._actions if a.option_strings}
    defaults = FusionConfig()
    assert f"(default {defaults.depth_max_m:g})" in helps["--depth-max"]
    assert f"(default {defaults.tracking})" in helps["--tracking"]
    # left None, so that --config FILE can set them: the flag given overrides the file, else the file, else the default
    assert run.get_default("tracking") is None and run.get_default("map") is None
    parsed = build_parser().parse_args(["run", "synthetic", "--out", "x"])
    from vkfusion.cli_fusion import config_from_args

    assert config_from_args(parsed) == FusionConfig()


@pytest.mark.parametrize("argv, message", [
    (["run", "synthetic", "--out", "x", "--frames", "0"], "argument --frames: must be a positive integer, got '0'"),
    (["run", "synthetic", "--out", "x", "--stride", "-2"], "argument --stride: must be a positive integer, got '-2'"),
    (["run", "synthetic", "--out", "x", "--start", "a"], "argument --start: must be an integer >= 0, got 'a'"),
    (["run", "synthetic"], "the following arguments are required: --out"),
])
def test_usage_errors_are_one_line_in_cli_terms(capsys, argv, message):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err == f"vkfusion: error: {message} (see vkfusion run --help)\n"


@pytest.mark.parametrize("where", ["after", "before"])
def test_verbose_prints_format_intrinsics_depth_scale_and_config(tmp_path, capsys, where):
    folder = tum_folder(tmp_path, n=3)
    args = ["run", str(folder), "--out", str(tmp_path / "out"), "--intrinsics", "30,30,15.5,11.5", "--frames", "2"]
    assert main(args + ["-v"] if where == "after" else ["-v"] + args) == 0
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert (f"{folder}: format tum, 2 frames; intrinsics 32x24 fx=30 fy=30 cx=15.5 cy=11.5 (from "
            "intrinsics override); depth scale 5000 per metre") in captured.out.splitlines()
    config = [line for line in err if line.startswith("vkfusion: config: ")]
    assert "vkfusion: config: depth_max_m = 4.0" in config and "vkfusion: config: health.min_inliers = 300" in config
    fields = FusionConfig().to_dict()  # nested sections (health, relocalisation) print one line per field
    assert len(config) == sum(len(v) if isinstance(v, dict) else 1 for v in fields.values())
    assert "vkfusion: config: relocalisation.candidates = 3" in config


def test_every_run_prints_what_was_detected_in_one_line_and_only_verbose_the_config(tmp_path, capsys):
    assert main(["run", "synthetic:frames=2,width=96,height=72", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert "vkfusion: config:" not in captured.err
    assert captured.out.startswith("synthetic: format synthetic, 2 frames; intrinsics 96x72"), captured.out


def test_headless_view_without_save_writes_to_the_default_folder_with_mesh_and_trajectory(tmp_path):
    out = subprocess.run([sys.executable, "-m", "vkfusion", "view", "synthetic:frames=2,width=96,height=72",
                          "--headless", "--size", "96x72"], capture_output=True, text=True, timeout=300,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    folder = tmp_path / "vkfusion-view"
    assert sorted(p.name for p in folder.iterdir()) == [".vkfusion-outputs", "frame_00000.png", "frame_00001.png",
                                                         "mesh.ply", "trajectory.txt"]
    assert f"drew 2 frames to vkfusion-view; saved {folder.relative_to(tmp_path) / 'mesh.ply'}" in out.stdout
