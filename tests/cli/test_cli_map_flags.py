"""The map flags: --map, --voxel-size for both maps, the dense box flags (issue: sparse map)."""
from __future__ import annotations

import pytest

from vkfusion.cli import build_parser, main
from vkfusion.cli_fusion import config_from_args, normalise_argv
from vkfusion.config import DEFAULT_VOXEL_SIZE_M


def _config(*flags):
    return config_from_args(build_parser().parse_args(normalise_argv(["run", "synthetic", "--out", "o", *flags])))


def test_defaults_are_the_sparse_map_at_the_default_voxel_size():
    c = _config()
    assert c.map == "sparse" and c.voxel_size_m == DEFAULT_VOXEL_SIZE_M and c.volume_resolution is None


def test_voxel_size_works_for_both_maps():
    assert _config("--voxel-size", "0.005").voxel_size_m == 0.005
    dense = _config("--map", "dense", "--voxel-size", "0.02")
    assert dense.volume_resolution == (384,) * 3 and dense.volume_size_m == pytest.approx((7.68,) * 3)


def test_dense_box_from_any_two_and_negative_origin_without_equals():
    c = _config("--map", "dense", "--volume-size", "4,3,4", "--voxel-size", "0.01", "--volume-origin", "-2,-1.5,0")
    assert c.volume_resolution == (400, 300, 400) and c.volume_origin_m == (-2.0, -1.5, 0.0)
    assert _config("--map", "dense", "--resolution", "128").voxel_size_m == pytest.approx(4.0 / 128)


def test_volume_origin_errors_name_the_flag(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", "synthetic", "--out", "o", "--map", "dense", "--volume-origin", "1,2"])
    assert exit_.value.code == 2
    assert "--volume-origin must be X,Y,Z" in capsys.readouterr().err


def test_help_states_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default sparse" in text and f"default {DEFAULT_VOXEL_SIZE_M}" in text
    assert "default 4 voxels, at least 2.5 cm" in text and "centred on the first camera's optical axis" in text
