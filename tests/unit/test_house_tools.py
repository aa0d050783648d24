"""tools/make_house.py writes a house walk the TUM loader reads, with house.json naming its layout;
tools/house_eval.py scores a run against that layout's surface; tools/mirror_walk.py mirrors a walk
and tells a bias that does not mirror from drift that does."""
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
import mirror_walk  # noqa: E402
from vkfusion.io.trajectory import read_trajectory, write_tum  # noqa: E402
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


def test_mirror_walk_writes_the_walk_mirrored_left_to_right(hall_folder, tmp_path):
    fx, fy, cx, cy = mirror_walk.write(hall_folder, tmp_path, frames=2)
    walk_fx_fy_cx_cy = tuple(float(v) for v in (hall_folder / "intrinsics.txt").read_text().splitlines()[1].split(","))
    assert (fx, fy, cx, cy) == pytest.approx((walk_fx_fy_cx_cy[0], walk_fx_fy_cx_cy[1], 31 - walk_fx_fy_cx_cy[2],
                                              walk_fx_fy_cx_cy[3]), abs=1e-6)
    with open_data(str(hall_folder), intrinsics=walk_fx_fy_cx_cy) as walk, \
            open_data(str(tmp_path), intrinsics=(fx, fy, cx, cy)) as mirrored:
        pairs = list(zip(walk, mirrored))
    assert len(pairs) == 2
    S = np.diag([-1.0, 1.0, 1.0, 1.0])
    for a, b in pairs:
        np.testing.assert_array_equal(b.depth_m, a.depth_m[:, ::-1])
        np.testing.assert_array_equal(b.color, a.color[:, ::-1])
        np.testing.assert_allclose(b.T_world_cam_gt, S @ a.T_world_cam_gt @ S, atol=1e-6)
        assert np.linalg.det(b.T_world_cam_gt[:3, :3]) == pytest.approx(1.0)


def _run_with_yaw_error(house, run, deg_per_frame, mirrored_error):
    """A run of `house` whose frame k is off by k * deg_per_frame about the scene's z; the mirror
    image of that error when mirrored_error (what an unbiased tracker gives on the mirrored walk)."""
    run.mkdir()
    t, poses = read_trajectory(house / "groundtruth.txt")
    sign = -1.0 if mirrored_error else 1.0
    est = []
    for k, T in enumerate(poses):
        a = np.radians(sign * deg_per_frame * k)
        R = np.eye(4)
        R[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
        est.append(R @ T)
    write_tum(run / "trajectory.txt", t, np.array(est))


@pytest.mark.parametrize("mirrored_error, bias_deg", [(True, 0.0), (False, 0.2)])
def test_mirror_walk_compare_tells_bias_from_drift(hall_folder, tmp_path, mirrored_error, bias_deg):
    mirror = tmp_path / "mirror"
    mirror_walk.write(hall_folder, mirror, frames=None)
    _run_with_yaw_error(hall_folder, tmp_path / "run", 0.1, mirrored_error=False)
    _run_with_yaw_error(mirror, tmp_path / "mirror_run", 0.1, mirrored_error=mirrored_error)
    rows = mirror_walk.compare(hall_folder, tmp_path / "run", mirror, tmp_path / "mirror_run", step=1)
    assert [r["frame"] for r in rows] == [0, 1, 2]
    assert rows[2]["yaw_deg"] == pytest.approx(0.2, abs=1e-6)
    assert rows[2]["mirror_yaw_deg"] == pytest.approx(-0.2 if mirrored_error else 0.2, abs=1e-6)
    assert rows[2]["bias_deg"] == pytest.approx(bias_deg, abs=1e-6)
