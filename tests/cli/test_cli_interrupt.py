"""An interrupted run writes what it fused (summary says so, exit 128 + the signal: 130 SIGINT, 143
SIGTERM); outputs are never truncated."""
from __future__ import annotations

import json
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from vkfusion.io import files, trajectory
from vkfusion.io.trajectory import read_trajectory, write_tum


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_finishes_the_frame_and_writes_everything(tmp_path, sig):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "vkfusion", "run", "synthetic:frames=2000,width=96,height=72",
                             "--voxel-size", "0.05", "--out", str(out)],  # coarse voxels: quick frames
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        for line in proc.stderr:  # progress lines (not a terminal): one every 5 s
            done = re.match(r"(\d+)/2000 frames ", line)
            if done and int(done.group(1)) >= 20:
                break
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 128 + sig, stderr  # 130 SIGINT, 143 SIGTERM
    assert f"{sig.name}: finishing the current frame" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["interrupted_by"] == sig.name
    assert int(done.group(1)) <= summary["frames"] < 2000
    stamps, _ = read_trajectory(out / "trajectory.txt")
    assert len(stamps) == summary["frames"]
    assert (out / "mesh.ply").stat().st_size > 1000
    assert f"; interrupted by {sig.name}" in stdout
    assert sorted(p.name for p in out.iterdir()) == [files.MANIFEST, "mesh.ply", "render.png", "summary.json",
                                                     "trajectory.txt"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_partial_one(tmp_path, monkeypatch):
    path = tmp_path / "trajectory.txt"
    poses = np.stack([np.eye(4)] * 5)
    write_tum(path, np.arange(5.0), poses)
    before = path.read_text()
    calls = []

    def failing(T):
        calls.append(T)
        if len(calls) == 3:
            raise RuntimeError("disk on fire")
        return real(T)

    real = trajectory.tq_from_pose
    monkeypatch.setattr(trajectory, "tq_from_pose", failing)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_tum(path, np.arange(5.0) + 10, poses)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.txt"]


def test_output_errors_name_the_path(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError, match="exists and is not a folder") as info:
        files.output_folder(tmp_path / "file" / "out")
    assert info.value.filename == str(tmp_path / "file")
    with pytest.raises(FileNotFoundError, match="folder .*missing does not exist") as info:
        with files.atomic_output(tmp_path / "missing" / "x.png"):
            pass
    assert info.value.filename == str(tmp_path / "missing" / "x.png")
