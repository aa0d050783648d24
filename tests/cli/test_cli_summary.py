"""summary.json says what was read and warns, naming the likely cause, when a result is bad."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from data_paths import dataset
from fake_data import seven_scenes_folder, tum_folder

from vkfusion.cli import main
from vkfusion.checks import loss_kind, lost_frames_warning
from vkfusion.cli_fusion import POOR_RESULT_EXIT

K_SMALL = "30,30,15.5,11.5"


def _run(tmp_path, data, *flags, env=None):
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "vkfusion", "run", str(data), "--out", str(out), *flags],
                          capture_output=True, text=True, timeout=300, env={**os.environ, **(env or {})})
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None
    return done, summary


def test_summary_describes_the_data_and_has_no_warning_for_a_good_run(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "synthetic:frames=6,width=160,height=120,seed=2", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["data"] == "synthetic" and s["format"] == "synthetic" and s["depth_scale"] == 1.0
    assert s["intrinsics"] == {"width": 160, "height": 120, "fx": 131.25, "fy": 131.25, "cx": 79.5, "cy": 59.5,
                               "source": "synthetic"}
    assert s["warnings"] == [] and s["lost_frames"] == [] and s["interrupted"] is False
    assert s["validation_messages"] == 0


def test_validation_messages_is_null_when_validation_is_off(tmp_path):
    done, s = _run(tmp_path, "synthetic:frames=3,width=96,height=72", env={"VKFUSION_VALIDATION": "0"})
    assert done.returncode == 0, done.stderr
    assert "validation_messages" in s and s["validation_messages"] is None


def test_wrong_depth_scale_is_named_on_stderr_and_in_the_summary(tmp_path):
    folder = tum_folder(tmp_path, n=4)  # depth about 1 m at TUM's 5000 units per metre
    done, s = _run(tmp_path, folder, "--intrinsics", K_SMALL, "--depth-scale", "1000")
    assert done.returncode == POOR_RESULT_EXIT, done.stderr  # nothing fused: a result not to use
    assert s["data"] == str(folder) and s["format"] == "tum" and s["depth_scale"] == 1000.0
    assert s["intrinsics"]["source"] == "intrinsics override"
    scale, depth, lost, empty = s["warnings"]
    assert scale.startswith("--depth-scale 1000 differs from the 5000 raw units per metre that the tum format")
    assert depth.startswith("100% of the depth measurements lie outside the depth range 0.2..4 m (median depth 5.")
    assert "--depth-scale" in depth and "--depth-max" in depth
    assert lost.startswith("3 of 4 frames were lost") and "--depth-scale" in lost
    assert empty.startswith("the mesh is empty (0 vertices)")
    warned = [line for line in done.stderr.splitlines() if line.startswith("vkfusion: warning: ")]
    assert warned == [f"vkfusion: warning: {w}" for w in s["warnings"]]
    assert [f["index"] for f in s["lost_frames"]] == [1, 2, 3] and all(f["reason"] for f in s["lost_frames"])


@pytest.mark.realdata
def test_tum_with_millimetre_depth_scale_warns(tmp_path):
    """The issue's case: --depth-scale 1000 on TUM (5000 per metre) loses 15 of 16 frames silently."""
    done, s = _run(tmp_path, dataset("tum-fr3-long-office-household-16"), "--depth-scale", "1000")
    assert done.returncode == POOR_RESULT_EXIT, done.stderr  # most frames lost: a result not to use
    assert s["lost"] >= 8 and len(s["lost_frames"]) == s["lost"]
    assert any("outside the depth range" in w and "--depth-scale" in w for w in s["warnings"]), s["warnings"]
    assert any(w.startswith(f"{s['lost']} of 16 frames were lost") for w in s["warnings"]), s["warnings"]


def test_lost_frames_warning_threshold_and_loss_kinds():
    lost = [{"reason": "too few inliers (12 < 300)"}, {"reason": "too few inliers (40 < 300)"},
            {"reason": "degenerate solve"}]
    assert lost_frames_warning(lost, 6) is None  # half lost: no warning yet
    assert lost_frames_warning(lost, 5).startswith("3 of 5 frames were lost (most often: too few inliers, 2 frames")
    assert loss_kind("residual 41.0 mm > 30.0 mm") == "residual"
    assert loss_kind("ill-conditioned (condition number 2e+06)") == "ill-conditioned"


def _ply_header(path) -> str:
    data = path.read_bytes()
    return data[:data.index(b"end_header")].decode()


def test_depth_only_data_gives_a_mesh_without_colour(tmp_path, capsys):
    """7-Scenes-style data has no registered colour: no all-black vertex colours, and it is said."""
    from vkfusion import FusionConfig, KinectFusion
    from vkfusion.loaders import SyntheticLoader

    loader = SyntheticLoader(n_frames=3, width=96, height=72)
    fusion = KinectFusion(loader.intrinsics, FusionConfig())
    for frame in loader:
        frame.color = None
        fusion.process(frame)
    mesh = fusion.extract_mesh()
    assert fusion.color_frames == 0 and len(mesh.vertices) > 100 and mesh.visual.kind is None
    assert mesh.vertex_normals.shape == mesh.vertices.shape


def test_run_writes_colour_only_when_frames_carry_it(tmp_path, capsys):
    colour, plain = tmp_path / "colour", tmp_path / "plain"
    assert main(["run", "synthetic:frames=3,width=96,height=72", "--out", str(colour)]) == 0
    assert "no vertex colours" not in capsys.readouterr().out
    assert "property uchar red" in _ply_header(colour / "mesh.ply")
    assert json.loads((colour / "summary.json").read_text())["color_frames"] == 3
    assert main(["run", str(seven_scenes_folder(tmp_path, n=3)), "--out", str(plain)]) in (0, POOR_RESULT_EXIT)
    assert "mesh.ply (no vertex colours: no frame had registered colour)" in capsys.readouterr().out
    header = _ply_header(plain / "mesh.ply")
    assert "element vertex 0" not in header and "red" not in header
    assert json.loads((plain / "summary.json").read_text())["color_frames"] == 0
