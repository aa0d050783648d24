"""`vkfusion eval --gt FOLDER` on a data set folder equals the ATE `vkfusion run` put in summary.json:
frames of un-timestamped data and ground truth read from their folder share one clock (frame / 30 Hz)."""
from __future__ import annotations

import json

import pytest
from data_paths import dataset
from fake_data import icl_folder, redwood_folder, replica_folder, seven_scenes_folder, sun3d_folder, tum_folder

from vkfusion.cli import main
from vkfusion.cli_fusion import POOR_RESULT_EXIT

K_SMALL = "30,30,15.5,11.5"
FAKE = {  # folder maker, extra run flags
    "tum": (lambda t: tum_folder(t), ["--intrinsics", K_SMALL]),
    "7scenes": (lambda t: seven_scenes_folder(t, n=4), []),
    "redwood": (lambda t: redwood_folder(t, n=4), []),
    "icl-nuim": (lambda t: icl_folder(t, n=4), ["--intrinsics", K_SMALL]),
    "replica": (lambda t: replica_folder(t, n=4), []),
    "sun3d": (lambda t: sun3d_folder(t, n=4), []),
}


def run_then_eval(capsys, folder, out, *flags) -> tuple[dict, dict]:
    """(summary.json of `vkfusion run FOLDER --all-poses`, JSON of `vkfusion eval --gt FOLDER
    trajectory.txt`): every frame's pose is written, so both see the same poses, tracked or not
    (tiny fake frames and ICL-NUIM's frames far apart lose frames: exit 4, a poor result)."""
    assert main(["run", str(folder), "--out", str(out), "--all-poses", *flags]) in (0, POOR_RESULT_EXIT)
    capsys.readouterr()
    assert main(["eval", "--gt", str(folder), str(out / "trajectory.txt")]) == 0
    return json.loads((out / "summary.json").read_text()), json.loads(capsys.readouterr().out)


def check_same_ate(summary: dict, evaluated: dict) -> None:
    assert evaluated["ate"]["pairs"] == summary["ate"]["pairs"]
    assert evaluated["ate"]["rmse"] == pytest.approx(summary["ate_rmse_m"], abs=1e-7)


@pytest.mark.parametrize("fmt", sorted(FAKE))
def test_eval_against_the_folder_equals_the_run_summary(tmp_path, capsys, fmt):
    make, flags = FAKE[fmt]
    summary, evaluated = run_then_eval(capsys, make(tmp_path), tmp_path / "out", *flags)
    assert summary["ate"]["pairs"] == 4
    check_same_ate(summary, evaluated)


REAL = {  # data set, frames to fuse
    "7scenes-redkitchen": 20,
    "tum-fr3-long-office-household-16": 16,
    "icl-nuim-livingroom-5": 5,
    "redwood-livingroom1-5": 5,
    "replica-office0-4": 4,
    "sun3d-studyroom-2x50/fragment-2-rgbd-frames": 20,
}


@pytest.mark.realdata
@pytest.mark.e2e
@pytest.mark.parametrize("name", sorted(REAL))
def test_eval_against_the_real_folder_equals_the_run_summary(tmp_path, capsys, name):
    set_name, _, sequence = name.partition("/")
    summary, evaluated = run_then_eval(capsys, dataset(set_name) / sequence, tmp_path / "out",
                                       "--frames", str(REAL[name]))
    assert summary["ate"]["pairs"] >= 3
    check_same_ate(summary, evaluated)
