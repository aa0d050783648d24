"""The `vkfusion` commands on built-in data: devices, run, eval, demo."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import trimesh

from vkfusion.cli import main
from vkfusion.io.trajectory import read_trajectory


def test_version_and_devices():
    out = subprocess.run([sys.executable, "-m", "vkfusion", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("vkfusion ")
    out = subprocess.run([sys.executable, "-m", "vkfusion", "devices"], capture_output=True, text=True, check=True)
    assert "selected" in out.stdout and "maxStorageBufferRange" in out.stdout


def test_run_writes_mesh_trajectory_and_summary(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "synthetic:frames=8,width=160,height=120,seed=2", "--out", str(out), "--map", "dense",
            "--resolution", "96", "--volume-size", "4.8", "--volume-origin", "-2.4,-2.4,-1.0", "--depth-max", "4.5"]
    assert main(argv) == 0
    assert "fused 8 frames" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    for key in ("frames", "tracked", "lost", "skipped", "fps", "stage_ms", "device", "config", "ate_rmse_m", "rpe"):
        assert key in summary, key
    assert summary["frames"] == 8 and summary["lost"] == 0 and summary["validation_messages"] == 0
    assert summary["ate_rmse_m"] < 0.01  # 8 synthetic frames track to well under a centimetre
    assert {"surface_measurement", "icp", "tsdf_integrate", "raycast"} <= set(summary["stage_ms"])
    stamps, poses = read_trajectory(out / "trajectory.txt")
    assert len(stamps) == 8 and np.allclose(poses[0], np.eye(4), atol=1e-6)
    mesh = trimesh.load(out / "mesh.ply")
    assert len(mesh.vertices) > 1000 and mesh.visual.vertex_colors.shape[0] == len(mesh.vertices)
    assert main(["eval", "--gt", str(out / "trajectory.txt"), str(out / "trajectory.txt")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["ate"]["rmse"] < 1e-9


def test_demo_writes_a_picture(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--frames", "4"]) == 0
    printed = capsys.readouterr().out
    for name in ("mesh", "trajectory", "summary", "picture"):
        assert f"{name}: " in printed
    assert printed.startswith("synthetic: format synthetic, 4 frames; intrinsics 640x480")  # what was detected
    assert "fused 4 frames (4 tracked, 0 lost" in printed and "ATE RMSE" in printed
    assert json.loads((tmp_path / "summary.json").read_text())["outputs"]["render.png"] == "written"
    from PIL import Image

    image = np.asarray(Image.open(tmp_path / "render.png"))
    assert (image.sum(axis=2) > 0).mean() > 0.1  # the fused room is in the picture
