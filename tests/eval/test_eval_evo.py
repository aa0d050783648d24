"""ATE/RPE equal evo's on the same files (evo_ape tum GT EST --align, evo_rpe --delta 1 --delta_unit f)."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from data_paths import dataset

from vkfusion.errors import DataError
from vkfusion.eval import ate, plot_trajectories, rpe
from vkfusion.eval import cli
from vkfusion.io.trajectory import frame_time_s, pose_from_tq, read_trajectory, write_trajectory

evo_sync = pytest.importorskip("evo.core.sync", reason="evo not importable")
from evo.core import metrics  # noqa: E402
from evo.core.trajectory import PoseTrajectory3D  # noqa: E402
from evo.main_ape import ape  # noqa: E402
from evo.main_rpe import rpe as evo_rpe  # noqa: E402
from evo.tools import file_interface  # noqa: E402

MAX_DIFF = 0.02


def perturbed(P: np.ndarray, seed: int, sigma_m: float = 0.02) -> np.ndarray:
    """Poses moved by a rigid offset plus per-pose translation and rotation noise."""
    rng = np.random.default_rng(seed)
    offset = pose_from_tq([0.5, -0.2, 0.1], [0.1, 0.2, 0.0, 0.97])
    out = offset @ P
    out[:, :3, 3] += rng.normal(0, sigma_m, (len(P), 3))
    for T in out:
        T[:3, :3] = pose_from_tq([0, 0, 0], [*rng.normal(0, 0.005, 3), 1.0])[:3, :3] @ T[:3, :3]
    return out


def evo_ape_stats(gt_path, est_path):
    ref = file_interface.read_tum_trajectory_file(str(gt_path))
    est = file_interface.read_tum_trajectory_file(str(est_path))
    ref, est = evo_sync.associate_trajectories(ref, est, max_diff=MAX_DIFF)
    result = ape(ref, est, metrics.PoseRelation.translation_part, align=True)
    return result.stats, len(est.timestamps)


def check_against_evo(gt_path, est_path):
    ours = ate(gt_path, est_path, MAX_DIFF)
    theirs, pairs = evo_ape_stats(gt_path, est_path)
    assert ours["pairs"] == pairs
    for key in ("rmse", "mean", "median", "std", "min", "max"):
        assert ours[key] == pytest.approx(theirs[key], abs=1e-6)
    return ours


@pytest.mark.realdata
def test_tum_groundtruth_vs_perturbed_subsampled_copy(tmp_path):
    gt = dataset("tum-fr3-long-office-household-16") / "groundtruth.txt"
    t, P = read_trajectory(gt)
    est = tmp_path / "est.txt"
    write_trajectory(est, t[::3] + 0.004, perturbed(P, 1)[::3])
    ours = check_against_evo(gt, est)
    assert 2000 < ours["pairs"] < 3000 and 0.01 < ours["rmse"] < 0.06


@pytest.mark.realdata
def test_seven_scenes_poses_vs_perturbed_copy(tmp_path):
    t, P = read_trajectory(dataset("7scenes-redkitchen"))
    gt, est = tmp_path / "gt.txt", tmp_path / "est.txt"
    write_trajectory(gt, t, P)
    write_trajectory(est, t, perturbed(P, 2))
    check_against_evo(gt, est)
    folder_result = ate(dataset("7scenes-redkitchen"), est, MAX_DIFF)
    assert folder_result["rmse"] == pytest.approx(ate(gt, est)["rmse"], abs=1e-6)


def synthetic_circle(n: int) -> np.ndarray:
    out = []
    for i in range(n):
        a = 2 * np.pi * i / n
        out.append(pose_from_tq([np.cos(a), np.sin(a), 0.1 * a], [0, 0, np.sin(a / 2), np.cos(a / 2)]))
    return np.stack(out)


def test_synthetic_ate_and_rpe_against_evo(tmp_path):
    P = synthetic_circle(200)
    t = 5.0 + np.arange(200) / 30
    gt, est = tmp_path / "gt.txt", tmp_path / "est.txt"
    write_trajectory(gt, t, P)
    write_trajectory(est, t + 0.005, perturbed(P, 3, sigma_m=0.01))
    check_against_evo(gt, est)
    ref = file_interface.read_tum_trajectory_file(str(gt))
    e = file_interface.read_tum_trajectory_file(str(est))
    ref, e = evo_sync.associate_trajectories(ref, e, max_diff=MAX_DIFF)
    ours = rpe(gt, est, delta_s=1 / 30 - 1e-6)
    for relation, prefix in ((metrics.PoseRelation.translation_part, "trans_"),
                             (metrics.PoseRelation.rotation_angle_deg, "rot_")):
        theirs = evo_rpe(ref, e, relation, delta=1, delta_unit=metrics.Unit.frames).stats
        for key in ("rmse", "mean", "median", "max"):
            assert ours[prefix + key] == pytest.approx(theirs[key], abs=1e-6)


def test_exact_copy_has_zero_error_and_frame_numbered_formats_match_frame_to_frame(tmp_path):
    P = synthetic_circle(30)
    t = frame_time_s(np.arange(30))  # the clock of frame-numbered formats: frame / 30 Hz
    write_trajectory(tmp_path / "gt.log", t, P)
    write_trajectory(tmp_path / "est.txt", t, P @ pose_from_tq([1, 2, 3], [0, 0, 0, 1]), fmt="matrix")
    result = ate(tmp_path / "gt.log", (t, P))
    assert result["rmse"] < 1e-9 and result["pairs"] == 30
    assert ate(tmp_path / "gt.log", tmp_path / "est.txt")["pairs"] == 30
    assert rpe(tmp_path / "gt.log", (t, P), delta_s=1 / 30)["pairs"] == 29


def test_no_matching_timestamps_is_data_error(tmp_path):
    P = synthetic_circle(10)
    write_trajectory(tmp_path / "gt.txt", np.arange(10) + 1000.0, P)
    write_trajectory(tmp_path / "est.txt", np.arange(10.0), P)
    with pytest.raises(DataError, match="only 0 poses match ground truth"):
        ate(tmp_path / "gt.txt", tmp_path / "est.txt")


def test_plot_and_cli(tmp_path, capsys):
    P = synthetic_circle(60)
    t = np.arange(60) / 30
    write_trajectory(tmp_path / "gt.txt", t, P)
    write_trajectory(tmp_path / "est.txt", t, perturbed(P, 4, 0.01))
    png = plot_trajectories(tmp_path / "gt.txt", tmp_path / "est.txt", tmp_path / "p.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    parser = argparse.ArgumentParser()
    cli.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["eval", "--gt", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"),
                              "--plot", str(tmp_path / "q.png")])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ate"]["pairs"] == 60 and out["rpe"]["pairs"] == 30 and (tmp_path / "q.png").is_file()


def test_plot_has_the_ate_in_its_title_and_readable_time_ticks(tmp_path):
    from vkfusion.eval.plot import trajectory_figure

    P = synthetic_circle(90)
    t = 1341847980.7 + np.arange(90) / 30  # TUM-style absolute timestamps
    write_trajectory(tmp_path / "gt.txt", t, P)
    write_trajectory(tmp_path / "est.txt", t, perturbed(P, 5, 0.01))
    fig = trajectory_figure(tmp_path / "gt.txt", tmp_path / "est.txt")
    fig.canvas.draw()
    rmse = ate(tmp_path / "gt.txt", tmp_path / "est.txt")["rmse"]
    assert fig._suptitle.get_text().startswith(f"ATE RMSE {rmse * 100:.2f} cm over 90 poses (3.0 s)")
    over_time = fig.axes[1]
    assert over_time.get_xlabel() == "time since the first matched pose [s]"
    assert over_time.xaxis.get_offset_text().get_text() == ""
    ticks = [float(label.get_text().replace("\N{MINUS SIGN}", "-")) for label in over_time.get_xticklabels()]
    assert min(ticks) <= 0.0 and 2.5 <= max(ticks) <= 4.0  # seconds from the start, not 1.3e9
    assert all(len(axis.get_ticklocs()) <= 7 for axis in (fig.axes[0].xaxis, fig.axes[0].yaxis))  # no overlaps
