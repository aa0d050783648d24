"""tools/track_report.py and tools/fast_orbits.py on short synthetic runs."""
from __future__ import annotations

import json
import sys
from types import SimpleNamespace

from data_paths import REPO_ROOT

TOOLS = REPO_ROOT / "tools"
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))

import fast_orbits  # noqa: E402
import track_report  # noqa: E402


def test_track_report_prints_every_frame_and_writes_json_and_plot(tmp_path, monkeypatch, capsys):
    out = tmp_path / "report"
    monkeypatch.setattr(sys, "argv", ["track_report.py", "synthetic:frames=4,width=160,height=120", "--out", str(out)])
    assert track_report.main() == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 5 and lines[0].split()[1] == "initialised" and "L2" in lines[1] and "err" in lines[1]
    report = json.loads((out / "track_report.json").read_text())
    assert report["frames"] == 4 and report["lost"] == 0 and report["ate_cm"] < 1.0
    row = report["rows"][1]
    assert 0.5 < row["coverage"] <= 1.0 and set(row["levels"]) == {"1", "2"}
    assert row["levels"]["2"]["first"]["valid"] > 0 and (out / "track_report.png").stat().st_size > 0


def test_level_figures_keep_the_first_and_last_step_of_each_level():
    from vkfusion.icp import IcpStep

    steps = [IcpStep(2, 10, 20, 0.004), IcpStep(2, 12, 20, 0.003), IcpStep(1, 40, 80, 0.002)]
    figures = track_report.level_figures(steps)
    assert figures[2]["first"] == {"inliers": 10, "valid": 20, "rms_mm": 4.0}
    assert figures[2]["last"]["inliers"] == 12 and figures[1]["first"] == figures[1]["last"]


def test_fast_orbits_reports_each_seed(capsys):
    args = SimpleNamespace(frames=6, radius=2.0, step_deg=1.0, width=160, height=120, map="sparse", path="orbit",
                           config=None, light="none", exposure=None)
    report = fast_orbits.run_seed(2, args)
    assert report["seed"] == 2 and report["frames"] == 6 and report["lost"] == []
    assert 3.0 <= report["step_cm"][0] <= report["step_cm"][1] <= 4.0 and report["ate_cm"] < 1.0
    assert report["config_file_fields"] == []


def test_fast_orbits_takes_fields_from_a_config_file(tmp_path):
    path = tmp_path / "old_reference.toml"
    path.write_text("icp_photometric_reference_max_m = 0.0\nicp_photometric_reference_max_deg = 0.0\n")
    args = SimpleNamespace(frames=3, radius=2.0, step_deg=1.0, width=80, height=60, map="sparse", path="orbit",
                           config=str(path), light="none", exposure=None)
    report = fast_orbits.run_seed(1, args)
    assert report["config_file_fields"] == ["icp_photometric_reference_max_deg", "icp_photometric_reference_max_m"]


def test_fast_orbits_walks_the_wall_room_and_the_corridor():
    for path in ("wall", "corridor"):
        args = SimpleNamespace(frames=3, radius=2.0, step_deg=1.0, width=80, height=60, map="sparse", path=path,
                               config=None, light="none", exposure=None)
        report = fast_orbits.run_seed(1, args)
        assert report["frames"] == 3 and 3.3 <= report["step_cm"][0] <= report["step_cm"][1] <= 4.0, report


def test_fast_orbits_lights_the_colour_from_the_camera_and_steps_the_exposure(monkeypatch):
    """--light camera and --exposure FRAME reach the sequence (the colour it renders changes)."""
    from vkfusion.synthetic import sequence

    made = []
    original = sequence.fast_motion_sequence
    monkeypatch.setattr(sequence, "fast_motion_sequence", lambda *a, **k: made.append(k) or original(*a, **k))
    args = SimpleNamespace(frames=3, radius=2.0, step_deg=1.0, width=80, height=60, map="sparse", path="orbit",
                           config=None, light="camera", exposure=1)
    report = fast_orbits.run_seed(1, args)
    assert report["frames"] == 3
    assert made[0]["light"] is not None and made[0]["exposure"].start == 1
