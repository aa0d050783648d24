"""--map-budget, --save-map and --load-map of `vkfusion run` (issue #22: building-scale maps)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from vkfusion.cli import build_parser, main
from vkfusion.cli_fusion import config_from_args, normalise_argv
from vkfusion.config import DEFAULT_MAP_BUDGET_CAP_MB, FusionConfig, default_map_budget_mb
from vkfusion.io.trajectory import read_tum
from vkfusion.maps import make_map, map_budget_mb

DATA = "synthetic:frames=16,width=160,height=120"


def _config(*flags):
    return config_from_args(build_parser().parse_args(normalise_argv(["run", "synthetic", "--out", "o", *flags])))


def test_the_budget_flag_sets_the_config_and_the_default_follows_the_device():
    assert _config("--map-budget", "256").map_budget_mb == 256.0 and _config().map_budget_mb is None
    assert default_map_budget_mb(2 * 2**30) == 512.0  # a quarter of a 2 GiB heap (lavapipe's)
    assert default_map_budget_mb(64 * 2**30) == DEFAULT_MAP_BUDGET_CAP_MB
    vol = make_map(FusionConfig(map_budget_mb=64))
    assert vol.device_budget_bytes == 64 * 2**20 and map_budget_mb(FusionConfig()) > 0


@pytest.mark.parametrize("flags, message", [(("--map-budget", "0"), "--map-budget must be a positive number"),
                                            (("--map", "dense", "--map-budget", "100"), "sparse map only")])
def test_bad_budgets_are_refused_naming_the_flag(capsys, flags, message):
    assert main(["run", "synthetic", "--out", "o", *flags]) == 2
    assert message in capsys.readouterr().err


def run(tmp_path, name, *flags):
    assert main(["run", DATA, "--out", str(tmp_path / name), "--voxel-size", "0.02", *flags]) == 0
    return json.loads((tmp_path / name / "summary.json").read_text())


def test_a_run_stays_within_its_budget_and_reports_memory(tmp_path):
    s = run(tmp_path, "a", "--map-budget", "40")
    assert 0 < s["map_device_bytes_peak"] <= 40 * 2**20 == s["map_budget_bytes"]
    for key in ("map_host_bytes", "swapped_out_blocks", "swap_outs", "swap_ins", "dropped_blocks"):
        assert key in s


def test_save_load_and_go_on_continues_the_uninterrupted_run(tmp_path):
    whole = run(tmp_path, "whole")
    run(tmp_path, "first", "--frames", "8", "--save-map", str(tmp_path / "map.npz"))
    assert json.loads((tmp_path / "first" / "summary.json").read_text())["outputs"]["map.npz"] == "written"
    rest = run(tmp_path, "rest", "--start", "8", "--load-map", str(tmp_path / "map.npz"))
    assert rest["lost"] == 0 and whole["lost"] == 0
    _, poses_whole = read_tum(tmp_path / "whole" / "trajectory.txt")
    _, poses_rest = read_tum(tmp_path / "rest" / "trajectory.txt")
    # the continued run's world is the first run's: its poses follow the uninterrupted ones
    assert np.abs(poses_rest[:, :3, 3] - poses_whole[8:, :3, 3]).max() < 0.005
    a = trimesh.load(tmp_path / "whole" / "mesh.ply", process=False)
    b = trimesh.load(tmp_path / "rest" / "mesh.ply", process=False)
    assert abs(len(b.vertices) - len(a.vertices)) < 0.02 * len(a.vertices)
    from scipy.spatial import cKDTree

    assert np.median(cKDTree(a.vertices).query(b.vertices)[0]) < 0.002


def test_a_loaded_map_fixes_the_voxel_size(tmp_path, capsys):
    run(tmp_path, "first", "--frames", "4", "--save-map", str(tmp_path / "map.npz"))
    assert main(["run", DATA, "--out", str(tmp_path / "x"), "--voxel-size", "0.01", "--load-map",
                 str(tmp_path / "map.npz")]) == 2
    assert "differs from the loaded map's 0.02" in capsys.readouterr().err


def test_a_budget_too_small_for_the_map_is_said_in_mib(tmp_path, capsys):
    assert main(["run", "synthetic:frames=2,width=96,height=72", "--out", str(tmp_path / "out"),
                 "--map-budget", "4"]) == 2
    err = capsys.readouterr().err
    assert "a device budget of 4.0 MiB is below the" in err and " MiB the map needs for " in err, err
