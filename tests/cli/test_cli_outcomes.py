"""What a run's outcome tells its user (issue: what users of a reconstruction tool expect from its
CLI): exit statuses a script can act on, nothing lost when a run stops early, a trajectory of the
frames that were tracked, advice that follows the evidence, and no stale files from an earlier run."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from data_paths import dataset
from fake_data import depth_raw, seven_scenes_folder, tum_folder, write_png16

from vkfusion.camera import Intrinsics
from vkfusion.checks import (ate_frames_warning, ate_warning, frame_ranges, intrinsics_warning, lost_frames_warning,
                             uncertain_frames_warning, weak_tracking_warning)
from vkfusion.cli import main
from vkfusion.cli_fusion import BAD_FRAME_EXIT, POOR_RESULT_EXIT, run_report
from vkfusion.config import FusionConfig
from vkfusion.io.trajectory import read_trajectory
from vkfusion.loaders import SyntheticLoader
from vkfusion.run import run_sequence
from vkfusion.synthetic import FailureSpec


def _summary(out) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_on_bad_frame_stop_writes_what_was_fused(tmp_path, capsys):
    folder = seven_scenes_folder(tmp_path, n=5)
    write_png16(folder / "frame-000003.depth.png", depth_raw(1500, shape=(24, 36)))  # the wrong size
    out = tmp_path / "out"
    assert main(["run", str(folder), "--out", str(out), "--on-bad-frame", "stop", "--voxel-size", "0.02"]) \
        == BAD_FRAME_EXIT
    err = capsys.readouterr().err
    assert "frame-000003.depth.png" in err and "stopped after 3 frames; what was fused is written" in err
    s = _summary(out)
    assert s["frames"] == 3 and "depth image is 36x24" in s["stopped_at_bad_frame"]
    assert (out / "trajectory.txt").is_file() and (out / "mesh.ply").is_file()


def test_a_run_with_no_usable_result_has_its_own_exit_status(tmp_path, capsys):
    """Depth scaled 20 times too small: every measurement under depth_min_m, nothing fused."""
    out = tmp_path / "out"
    from vkfusion.errors import DataWarning

    with pytest.warns(DataWarning, match="is the depth scale right"):
        status = main(["run", str(tum_folder(tmp_path, n=4)), "--out", str(out), "--depth-scale", "100000",
                       "--intrinsics", "30,30,15.5,11.5"])
    assert status == POOR_RESULT_EXIT
    s = _summary(out)
    assert "the mesh is empty" in s["poor_result"] and "poor result: " in capsys.readouterr().out
    assert (out / "trajectory.txt").is_file() and (out / "mesh.ply").is_file()  # still written


def _dark_run(tmp_path, all_poses: bool):
    loader = SyntheticLoader(n_frames=16, width=96, height=72, seed=2,
                             failure=FailureSpec(start=6, length=4, keep_fraction=0.0, jump_m=0.0, jump_deg=0.0))
    return run_sequence(loader, FusionConfig(voxel_size_m=0.03), tmp_path / ("all" if all_poses else "tracked"),
                        progress=False, all_poses=all_poses)


def test_lost_frames_stay_out_of_the_trajectory_unless_all_poses(tmp_path):
    tracked = _dark_run(tmp_path, all_poses=False)
    s = tracked.summary
    assert s["lost"] >= 4 and s["tracked"] + s["lost"] == s["frames"] == 16
    stamps, _ = read_trajectory(tracked.trajectory_path)
    lost_stamps = {f["timestamp_s"] for f in s["lost_frames"]}
    assert len(stamps) == s["tracked"] == s["trajectory_frames"] == s["ate_frames"]
    assert not lost_stamps & set(np.round(stamps, 6))
    assert f"over {s['tracked']} of 16 frames" in run_report(s)
    every = _dark_run(tmp_path, all_poses=True)
    stamps, _ = read_trajectory(every.trajectory_path)
    assert len(stamps) == 16 == every.summary["ate_frames"] and every.summary["all_poses"] is True


def test_main_prints_singular_and_plural_frames():
    s = {"frames": 1, "tracked": 1, "lost": 0, "skipped": 0, "fps": 2.0, "interrupted": False}
    assert run_report(s).startswith("fused 1 frame (1 tracked")
    s.update(frames=2, tracked=1, lost=1, interrupted=True, interrupted_by="SIGINT")
    assert run_report(s).startswith("fused 2 frames (1 tracked, 1 lost") and run_report(s).endswith(
        "; interrupted by SIGINT")


def test_lost_frame_advice_follows_the_evidence():
    far = [{"reason": "too few inliers (12 < 300)", "gt_step_deg": 40.0, "gt_step_m": 0.3}] * 4
    text = lost_frames_warning(far, 5)
    assert "the ground truth has the camera move 40 degrees and 30 cm" in text and "--depth-scale" not in text
    near = [{"reason": "unconstrained geometry (4 of 6 directions)", "gt_step_deg": 1.0, "gt_step_m": 0.01}] * 4
    assert "constrains the pose in too few directions" in lost_frames_warning(near, 5)
    unknown = [{"reason": "too few inliers (12 < 300)"}] * 4
    assert "moved too far between frames" in lost_frames_warning(unknown, 5)


def test_uncertain_frames_are_named_with_why_and_what_became_of_them():
    assert frame_ranges([3, 4, 5, 9, 11, 12]) == "3-5, 9, 11-12"
    assert frame_ranges(list(range(0, 40, 2)), most=3) == "0, 2, 4, ..."
    assert uncertain_frames_warning([]) is None
    doubted = [{"index": 52, "doubt": "ICP and features (80 inliers) disagree by 9.6 cm, 1.2 deg", "state": "lost"},
               {"index": 53, "doubt": "ICP and features (75 inliers) disagree by 13.6 cm, 2.0 deg", "state": "tracked"},
               {"index": 90, "doubt": "inlier ratio 0.30 < 0.7 x the recent 0.55", "state": "tracked"}]
    text = uncertain_frames_warning(doubted)
    assert text.startswith("tracking was uncertain at 3 frames (52-53, 90)"), text
    assert "ICP and features (2)" in text and "inlier ratio (1)" in text and "1 of them lost" in text
    assert "1 frame (90)" in uncertain_frames_warning(doubted[2:])


def test_the_frame_log_and_summary_carry_the_feature_figures(tmp_path):
    """A synthetic run with registered colour: every tracked frame has a feature fit, its
    disagreement with ICP in centimetres, one ICP start, no doubt (the prior predicts the orbit)."""
    import csv

    out, log = tmp_path / "out", tmp_path / "frames.csv"
    assert main(["run", "synthetic:frames=4,width=320,height=240,seed=2", "--out", str(out), "--log", str(log),
                 "--no-mesh", "--no-picture"]) == 0
    s = _summary(out)
    assert s["feature_frames"] == 3 and s["uncertain"] == 0 and s["uncertain_frames"] == []
    with log.open() as f:
        rows = list(csv.DictReader(f))
    for r in rows[1:]:
        assert int(r["feature_inliers"]) >= 30 and int(r["feature_matches"]) >= int(r["feature_inliers"])
        assert 0.0 <= float(r["feature_disagreement_m"]) < 0.01 and float(r["feature_disagreement_deg"]) < 0.5
        assert r["icp_starts"] == "1" and r["doubt"] == ""
    assert rows[0]["feature_disagreement_m"] == "nan" and rows[0]["icp_starts"] == "0"


@pytest.mark.realdata
def test_icl_frames_far_apart_are_said_to_be_far_apart(tmp_path):
    out = tmp_path / "out"
    main(["run", str(dataset("icl-nuim-livingroom-5")), "--out", str(out)])
    s = _summary(out)
    assert s["lost"] >= 3
    lost = [w for w in s["warnings"] if "frames were lost" in w]
    assert len(lost) == 1 and "the ground truth has the camera move" in lost[0], s["warnings"]
    assert "check the depth scale" not in lost[0]


@pytest.mark.parametrize("k, said", [
    ((640, 480, 300, 300, 100, 100), "the principal point (100, 100) lies far from the centre"),
    ((640, 480, -585, 585, 320, 240), "a negative fx (-585) mirrors the image"),
    ((640, 480, 60, 60, 320, 240), "fx 60 gives a 159 deg field of view"),
    ((640, 480, 585, 300, 320, 240), "differ by more than 1.25x"),
    ((640, 480, 585, 585, 319.5, 239.5), None),
    ((640, 480, 481.2, -480.0, 319.5, 239.5), None),  # ICL-NUIM's negative fy
    ((1200, 680, 600, 600, 599.5, 339.5), None),  # Replica
])
def test_implausible_intrinsics_are_warned(k, said):
    text = intrinsics_warning(Intrinsics(*k))
    assert (text is None) if said is None else said in text, text


def test_weak_tracking_and_a_large_ate_are_said():
    assert weak_tracking_warning(33, 1000) is None  # the kitchen
    assert "tracking was weak on 706 of 1800 frames (39 %)" in weak_tracking_warning(706, 1800)
    assert ate_warning(0.0246, 0.01) is None and ate_warning(None, 0.01) is None
    assert "is 152.0 cm, 152 voxels" in ate_warning(1.52, 0.01)


def test_a_run_with_implausible_intrinsics_says_so(tmp_path):
    folder = tum_folder(tmp_path, n=2)
    out = tmp_path / "out"
    main(["run", str(folder), "--out", str(out), "--intrinsics", "30,30,2,2", "--no-mesh", "--no-picture"])
    assert any("the intrinsics look implausible" in w for w in _summary(out)["warnings"])


@pytest.mark.realdata
def test_the_ate_says_over_how_many_poses_it_was_measured(tmp_path, capsys):
    assert ate_frames_warning(None, 16) is None and ate_frames_warning(16, 16) is None
    out = tmp_path / "out"
    main(["run", str(dataset("tum-fr3-long-office-household-16")), "--out", str(out), "--no-mesh", "--no-picture"])
    s = _summary(out)
    assert s["ate_frames"] == s["ate"]["pairs"] < s["trajectory_frames"] == 16  # frames before the first true pose
    skipped = 16 - s["ate_frames"]
    assert f"the ATE is over {s['ate_frames']} of the 16 written poses: the other {skipped}" in " ".join(s["warnings"])
    assert f"over {s['ate_frames']} of 16 frames" in capsys.readouterr().out


@pytest.mark.parametrize("flags, message", [
    (["--voxel-size", "5"], "--voxel-size is 5 m, above 0.5 m"),
    (["--truncation", "0.001"], "--truncation 0.001 m is under 2 voxels"),
    (["--map", "sparse", "--resolution", "64"], "--resolution applies to --map dense only"),
])
def test_absurd_map_flags_are_refused_naming_the_flag(tmp_path, capsys, flags, message):
    assert main(["run", "synthetic:frames=2,width=32,height=24", "--out", str(tmp_path / "o"), *flags]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "o").exists()


def test_a_reused_output_folder_keeps_no_stale_file(tmp_path):
    out = tmp_path / "out"
    assert main(["demo", "--out", str(out), "--frames", "2"]) == 0
    assert (out / "render.png").is_file()
    (out / "notes.txt").write_text("mine")
    assert main(["run", "synthetic:frames=2,width=32,height=24", "--out", str(out), "--voxel-size", "0.04"]) == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "mesh.ply", "notes.txt", "render.png", "summary.json", "trajectory.txt"]
    assert main(["run", "synthetic:frames=2,width=32,height=24", "--out", str(out), "--voxel-size", "0.04",
                 "--no-picture"]) == 0
    assert not (out / "render.png").exists()  # this run's own earlier picture is gone as well


def test_an_output_folder_that_cannot_be_created_is_named(tmp_path):
    done = subprocess.run([sys.executable, "-m", "vkfusion", "run", "synthetic:frames=2,width=32,height=24",
                           "--out", "/proc/vkfusion-out"], capture_output=True, text=True)
    assert done.returncode == 2
    assert "/proc/vkfusion-out: cannot create the output folder" in done.stderr, done.stderr


def test_the_dense_box_check_counts_every_frame():
    """A box that holds the first view but not the three after it, turned 90 degrees each: the
    warning gives the share over all tracked frames (a first-frame check saw 0 %)."""
    from types import SimpleNamespace

    from vkfusion.camera import Intrinsics
    from vkfusion.checks import DepthStats, map_warnings
    from vkfusion.frame import Frame
    from vkfusion.se3 import exp_so3

    intr = Intrinsics(40, 30, 30.0, 30.0, 19.5, 14.5)
    box = (np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 2.0]))
    stats = DepthStats(0.2, 4.0, intr, box)
    for k in range(4):
        T = np.eye(4)
        T[:3, :3] = exp_so3([0.0, np.pi / 2 * k, 0.0])
        stats.add(Frame(k, k / 30, np.full((30, 40), 1.5, np.float32)), T)
    stats.add(Frame(4, 4 / 30, np.full((30, 40), 1.5, np.float32)), None)  # lost: not counted
    assert stats.box_samples == 4 * 80 and stats.outside_box == 3 * 80
    dense = SimpleNamespace(kind="dense", summary=lambda: {})
    (warning,) = map_warnings(None, dense, stats)
    assert warning.startswith("75% of the depth measured (over every tracked frame) lies outside the dense map's box")


def test_a_plausible_but_wrong_depth_scale_is_named():
    from vkfusion.checks import depth_scale_warning, trajectory_scale_warning

    assert depth_scale_warning(1000.0, 1000.0, "7-Scenes") is None
    text = depth_scale_warning(5000.0, 1000.0, "7-Scenes")
    assert text.startswith("--depth-scale 5000 differs from the 1000 raw units per metre that the 7-Scenes format "
                           "defines")
    truth = [np.eye(4) for _ in range(10)]
    for i, G in enumerate(truth):
        G[:3, 3] = [0.1 * i, 0.0, 0.02 * i]
    shrunk = [G.copy() for G in truth]
    for T in shrunk:
        T[:3, 3] /= 5.0
    assert trajectory_scale_warning(truth, truth) is None
    assert "spread 0.20 times as far as the ground truth's" in trajectory_scale_warning(shrunk, truth)
    assert trajectory_scale_warning(shrunk, [None] * 10) is None


@pytest.mark.realdata
def test_the_kitchen_at_a_fifth_of_its_depth_scale_warns_twice(tmp_path):
    out = tmp_path / "out"
    main(["run", str(dataset("7scenes-redkitchen")), "--out", str(out), "--frames", "100", "--depth-scale", "5000",
          "--no-picture"])  # 100 frames: the camera's positions spread 19 cm
    warnings = _summary(out)["warnings"]
    assert any(w.startswith("--depth-scale 5000 differs from the 1000") for w in warnings), warnings
    assert any("times as far as the ground truth's" in w for w in warnings), warnings


def test_eval_says_how_many_poses_matched_and_takes_a_run_folder(tmp_path, capsys):
    from fake_data import poses, write_tum_lines

    gt = tmp_path / "gt.txt"
    write_tum_lines(gt, np.arange(5) * 1.0, poses(5))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    write_tum_lines(run_dir / "trajectory.txt", np.arange(100) * 0.05, poses(100))  # 5 of 100 match
    assert main(["eval", "--gt", str(gt), str(run_dir)]) == 4
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["traj"].endswith("trajectory.txt") and result["ate"]["pairs"] == 5
    assert result["ate"]["poses"] == 100
    assert "only 5 of the 100 estimated poses (5%) matched" in captured.err and "not the ground truth" in captured.err
    write_tum_lines(run_dir / "trajectory.txt", np.arange(6) * 1.0, poses(6))  # 5 of 6: a warning, exit 0
    assert main(["eval", "--gt", str(gt), str(run_dir)]) == 0
    assert "only 5 of the 6 estimated poses (83%) matched" in capsys.readouterr().err


def test_format_overrides_detection_and_a_renamed_tum_folder_warns(tmp_path, caplog):
    import shutil

    from fake_data import sun3d_folder

    from vkfusion import loaders

    copy = tmp_path / "studyroom"
    shutil.copytree(sun3d_folder(tmp_path / "src").parent, copy)
    (copy / "seq-a").rename(copy / "frag2")
    assert loaders.detect_format(copy / "frag2") == "7scenes"  # the same files as 7-Scenes: only names differ
    with loaders.open(copy / "frag2", format="sun3d") as loader:
        assert loader.format_name == "sun3d" and loader.color_registered
    with pytest.raises(ValueError, match="unknown format 'kinect'; known: tum, 7scenes"):
        loaders.open(copy / "frag2", format="kinect")
    office = tum_folder(tmp_path, n=2, name="office")
    (office / "rgb.txt").unlink()
    for depth in (office / "depth").iterdir():  # a Kinect's 640 x 480, which TUM's default intrinsics fit
        write_png16(depth, depth_raw(5000, shape=(480, 640)))
    with caplog.at_level("WARNING", logger="vkfusion"):
        loaders.open(office).close()
    assert "office: the folder name names no freiburg1/2/3 camera, so TUM's default intrinsics" in caplog.text


def test_progress_without_a_terminal_prints_every_few_seconds_with_elapsed_and_left():
    import io

    from vkfusion.progress import Progress

    t = [0.0]
    out = io.StringIO()
    bar = Progress(10, out, every_s=5.0, now=lambda: t[0])
    for i in range(10):
        t[0] += 1.5  # 1.5 s per frame: a line after frames 4 and 8 (>= 5 s apart) and at the end
        bar.update("tracked", 0)
    lines = out.getvalue().splitlines()
    assert len(lines) == 3, lines
    assert lines[0] == "4/10 frames    0.7 fps  0:06  0:09 left  last frame tracked, 0 lost"
    assert lines[-1].startswith("10/10 frames ") and "0:15  0:00 left" in lines[-1]


@pytest.mark.parametrize("kind", ["sparse", "dense"])
def test_a_map_saves_to_the_name_it_is_given(tmp_path, kind):
    from vkfusion import SparseTSDFVolume, TSDFVolume

    vol = SparseTSDFVolume(0.05) if kind == "sparse" else TSDFVolume((8, 8, 8), 0.05, (0.0, 0.0, 0.0))
    vol.save(tmp_path / "x.map")
    assert [p.name for p in tmp_path.iterdir()] == ["x.map"]
    assert type(vol).load(tmp_path / "x.map").voxel_size_m == pytest.approx(0.05)


def test_config_prints_the_defaults_a_run_reads_back_and_flags_override_the_file(tmp_path, capsys):
    from vkfusion.cli_fusion import config_from_args
    from vkfusion.cli import build_parser

    assert main(["config"]) == 0
    path = tmp_path / "defaults.toml"
    path.write_text(capsys.readouterr().out)
    parse = lambda *flags: build_parser().parse_args(["run", "synthetic", "--out", "o", *flags])  # noqa: E731
    assert config_from_args(parse("--config", str(path))) == FusionConfig()
    mine = tmp_path / "mine.toml"
    mine.write_text('voxel_size_m = 0.02\ntracking = "frame"\nicp_iterations = [2, 3, 4]\n[health]\nmin_inliers = 50\n')
    config = config_from_args(parse("--config", str(mine)))
    assert (config.voxel_size_m, config.tracking, config.icp_iterations) == (0.02, "frame", (2, 3, 4))
    assert config.health.min_inliers == 50 and config.health.min_inlier_ratio == FusionConfig().health.min_inlier_ratio
    config = config_from_args(parse("--config", str(mine), "--voxel-size", "0.03", "--tracking", "model"))
    assert (config.voxel_size_m, config.tracking) == (0.03, "model")
    (tmp_path / "bad.toml").write_text("voxel_size = 0.02\n")
    with pytest.raises(Exception, match="unknown field 'voxel_size'"):
        config_from_args(parse("--config", str(tmp_path / "bad.toml")))
    (tmp_path / "dense.toml").write_text('map = "dense"\nvolume_resolution = [64, 64, 64]\n')
    assert config_from_args(parse("--config", str(tmp_path / "dense.toml"))).volume_resolution == (64, 64, 64)


def test_known_poses_fuse_without_tracking(tmp_path, capsys):
    data = "synthetic:frames=6,width=96,height=72,seed=3"
    gt_run = tmp_path / "gt"
    assert main(["run", data, "--out", str(gt_run), "--poses", "gt", "--voxel-size", "0.03"]) == 0
    s = _summary(gt_run)
    assert s["known_poses"] == "gt" and s["tracked"] == 6 and s["ate_rmse_m"] < 1e-6
    from_file = tmp_path / "file"
    trajectory = gt_run / "trajectory.txt"
    assert main(["run", data, "--out", str(from_file), "--poses", str(trajectory), "--voxel-size", "0.03"]) == 0
    assert _summary(from_file)["ate_rmse_m"] < 1e-6
    _, a = read_trajectory(trajectory)
    _, b = read_trajectory(from_file / "trajectory.txt")
    assert np.allclose(a, b, atol=1e-6)
    partial = tmp_path / "partial.txt"  # frames 0 and 3 without a pose: skipped, not lost
    rows = [line for line in trajectory.read_text().splitlines(True) if not line.startswith("#")]
    partial.write_text("".join(line for i, line in enumerate(rows) if i not in (0, 3)))
    assert main(["run", data, "--out", str(tmp_path / "p"), "--poses", str(partial), "--voxel-size", "0.03"]) == 0
    s = _summary(tmp_path / "p")
    assert (s["frames"], s["lost"], s["skipped"]) == (4, 0, 2) and [f["index"] for f in s["skipped_frames"]] == [0, 3]
    assert all("no pose in" in f["problem"] for f in s["skipped_frames"])
    far = tmp_path / "far.txt"
    far.write_text("1000000000.0 0 0 0 0 0 0 1\n")
    capsys.readouterr()
    assert main(["run", data, "--out", str(tmp_path / "f"), "--poses", str(far), "--voxel-size", "0.03"]) == 2
    assert "none of the 6 frames has a pose stamped within" in capsys.readouterr().err
    no_gt = tum_folder(tmp_path, n=2, gt=False)
    assert main(["run", str(no_gt), "--out", str(tmp_path / "x"), "--poses", "gt", "--intrinsics", "30,30,15.5,11.5"]) \
        == 2
    err = capsys.readouterr().err
    assert "--poses gt:" in err and "has no ground truth" in err, err


def test_output_choices_mesh_format_point_cloud_picture_and_frame_log(tmp_path):
    import csv

    import trimesh
    from PIL import Image

    out, log = tmp_path / "out", tmp_path / "frames.csv"
    data = "synthetic:frames=4,width=96,height=72,seed=2"
    assert main(["run", data, "--out", str(out), "--voxel-size", "0.03", "--mesh-format", "obj", "--point-cloud",
                 "--log", str(log)]) == 0
    s = _summary(out)
    assert s["outputs"] == {"trajectory.txt": "written", "mesh.obj": "written", "points.ply": "written",
                            "render.png": "written", "frames.csv": "written"}
    mesh = trimesh.load(out / "mesh.obj", process=False)
    points = trimesh.load(out / "points.ply")
    assert len(mesh.vertices) > 1000 and len(points.vertices) == len(mesh.vertices)
    assert "nx" in (out / "points.ply").read_bytes()[:400].decode("ascii", "replace")
    picture = np.asarray(Image.open(out / "render.png"))
    assert picture.shape == (600, 800, 3) and (picture.max(axis=2) > 0).mean() > 0.15  # measured 0.21
    with log.open() as f:
        rows = list(csv.DictReader(f))
    assert [r["state"] for r in rows] == ["initialised", "tracked", "tracked", "tracked"]
    assert float(rows[1]["ms_tsdf_integrate"]) > 0 and rows[0]["ms_icp"] == "" and int(rows[1]["inliers"]) > 300
    bare = tmp_path / "bare"
    assert main(["run", data, "--out", str(bare), "--voxel-size", "0.03", "--no-mesh", "--no-picture"]) == 0
    assert sorted(p.name for p in bare.iterdir() if not p.name.startswith(".")) == ["summary.json", "trajectory.txt"]
