"""tools/make_house.py writes a house walk the TUM loader reads, with house.json naming its layout;
tools/house_eval.py scores a run against that layout's surface."""
from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
import trimesh

from data_paths import REPO_ROOT

TOOLS = REPO_ROOT / "tools"
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))

import house_eval  # noqa: E402
import make_house  # noqa: E402
from vkfusion.loaders import open as open_data  # noqa: E402
from vkfusion.synthetic.house import HOUSE_INFO_FILE, house_scene, house_walk, layout_of_folder  # noqa: E402


@pytest.fixture(scope="module")
def hall_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("hall")
    assert make_house.main(["--out", str(out), "--layout", "hall", "--seed", "2", "--first", "3",
                            "--width", "32", "--height", "24", "--jobs", "1"]) == 0
    return out


def test_make_house_writes_the_layout_and_a_loadable_walk(hall_folder):
    assert layout_of_folder(hall_folder) == "hall"
    assert (hall_folder / HOUSE_INFO_FILE).read_text().count('"seed": 2') == 1
    fx_fy_cx_cy = tuple(float(v) for v in (hall_folder / "intrinsics.txt").read_text().splitlines()[1].split(","))
    with open_data(str(hall_folder), intrinsics=fx_fy_cx_cy) as loader:
        frames = list(loader)
    assert len(frames) == 3 and frames[0].depth_m.shape == (24, 32)
    np.testing.assert_allclose(frames[2].T_world_cam_gt, house_walk(seed=2, layout="hall")[2], atol=1e-5)


def test_make_house_rejects_an_unknown_layout(tmp_path, capsys):
    with pytest.raises(SystemExit):
        make_house.main(["--out", str(tmp_path), "--layout", "attic", "--first", "1"])
    assert "--layout must be one of ring, hall" in capsys.readouterr().err


def test_house_eval_scores_the_mesh_against_the_folder_s_layout(hall_folder, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(hall_folder / "groundtruth.txt", run / "trajectory.txt")  # a perfect run in the scene's frame
    trimesh.Trimesh(vertices=house_scene("hall").true_mesh(0.1).vertices, process=False).export(run / "mesh.ply")
    scored = house_eval.mesh_accuracy(hall_folder, run, samples=2000)
    assert scored["anchored"]["median_m"] < 1e-3 and scored["aligned"]["median_m"] < 1e-3
    (hall_folder / HOUSE_INFO_FILE).rename(tmp_path / "info")  # scored as the ring, the walls miss
    try:
        assert house_eval.mesh_accuracy(hall_folder, run, samples=2000)["anchored"]["p90_m"] > 0.2
    finally:
        (tmp_path / "info").rename(hall_folder / HOUSE_INFO_FILE)
