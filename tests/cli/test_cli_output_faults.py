"""An output step that fails (a mesh over the device's buffer limit, a full disk, host memory) leaves
the other outputs written, small ones first, and is one `vkfusion: error:` line naming the file and
the cause, a summary.json warning and exit status 3; no traceback, no partial or temporary file."""
from __future__ import annotations

import errno
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vkfusion.cli import main
from vkfusion.cli_fusion import OUTPUT_FAILED_EXIT
from vkfusion.fusion import KinectFusion
from vkfusion.io import files
from vkfusion.io.trajectory import read_trajectory

DATA = "synthetic:frames=3,width=96,height=72,seed=1"
FRAMES = 3
# What the native module raises (std::invalid_argument -> ValueError) for the mesh of the house.
BUFFER_LIMIT = ("marching cubes: a mesh of 8169943 vertices and 15043477 triangles needs 12-byte arrays over "
                "maxStorageBufferRange (134217728 bytes)")
NO_SPACE = os.strerror(errno.ENOSPC)  # "No space left on device"


def _run(out: Path, capsys) -> tuple[int, list[str], list[str]]:
    """`vkfusion run DATA --out out` in-process: exit status, stdout lines, stderr lines."""
    status = main(["run", DATA, "--out", str(out), "--no-picture"])  # the outputs here: trajectory, summary, mesh
    captured = capsys.readouterr()
    return status, captured.out.splitlines(), captured.err.splitlines()


def _mesh_step_raises(monkeypatch, make_error) -> None:
    """Mesh extraction (whole, or streamed where the map has it) raises make_error()."""
    def failing(self, *args, **kwargs):
        raise make_error()

    for name in ("extract_mesh", "export_mesh"):
        if hasattr(KinectFusion, name):
            monkeypatch.setattr(KinectFusion, name, failing)


def _disk_full_for(monkeypatch, *names: str, fitting: dict[str, int] | None = None) -> None:
    """Writes of the files `names` go to /dev/full, but the first fitting[name]: the kernel's own
    ENOSPC on the write (a temporary file's own temporary file, if a writer nests them, too)."""
    if not os.path.exists("/dev/full"):
        pytest.skip("needs /dev/full")
    real = files.temporary_path
    writes = dict.fromkeys(names, 0)
    fitting = fitting or {}

    def temporary_path(path: Path) -> Path:
        tmp = real(path)
        name = next((n for n in names if Path(n).stem in path.name), None)
        if name is not None:
            writes[name] += path.name == name
            if writes[name] > fitting.get(name, 0):
                tmp.symlink_to("/dev/full")
        return tmp

    monkeypatch.setattr(files, "temporary_path", temporary_path)


def _errors(err: list[str]) -> list[str]:
    return [line for line in err if line.startswith("vkfusion: error:")]


def _check_written(out: Path, names: list[str]) -> dict | None:
    """Exactly `names` are in `out` (no partial or temporary file); the trajectory and the summary
    (returned) parse."""
    assert sorted(p.name for p in out.iterdir() if p.name != files.MANIFEST) == sorted(names)
    stamps, _ = read_trajectory(out / "trajectory.txt")
    assert len(stamps) == FRAMES
    return json.loads((out / "summary.json").read_text()) if "summary.json" in names else None


def _check_mesh_failed(out: Path, status: int, stdout: list[str], err: list[str], cause: str) -> None:
    assert status == OUTPUT_FAILED_EXIT == 3
    summary = _check_written(out, ["trajectory.txt", "summary.json"])
    line = f"mesh.ply: not written: {cause}"
    assert summary["warnings"] == [line]
    assert summary["outputs"] == {"trajectory.txt": "written", "mesh.ply": f"failed: {cause}"}
    assert summary["frames"] == FRAMES and summary["interrupted"] is False
    assert _errors(err) == [f"vkfusion: error: {line}"]
    assert not any("Traceback" in e for e in err)
    assert "mesh: not written" in stdout and f"summary: {out / 'summary.json'}" in stdout


def test_a_run_without_a_fault_writes_everything_and_exits_0(tmp_path, capsys):
    out = tmp_path / "out"
    status, stdout, err = _run(out, capsys)
    assert status == 0
    summary = _check_written(out, ["mesh.ply", "summary.json", "trajectory.txt"])
    assert summary["warnings"] == []
    assert summary["outputs"] == {"trajectory.txt": "written", "mesh.ply": "written"}
    assert (out / "mesh.ply").read_bytes().startswith(b"ply\nformat binary_little_endian")
    assert _errors(err) == [] and f"mesh: {out / 'mesh.ply'}" in stdout


def test_a_mesh_over_the_buffer_limit_leaves_trajectory_and_summary(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mesh.ply").write_bytes(b"an earlier run's mesh")
    _mesh_step_raises(monkeypatch, lambda: ValueError(BUFFER_LIMIT))
    status, stdout, err = _run(out, capsys)
    _check_mesh_failed(out, status, stdout, err, BUFFER_LIMIT)


def test_a_full_disk_at_the_mesh_leaves_trajectory_and_summary(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    _disk_full_for(monkeypatch, "mesh.ply")
    status, stdout, err = _run(out, capsys)
    _check_mesh_failed(out, status, stdout, err, f"{out / 'mesh.ply'}: {NO_SPACE}")


def test_a_disk_full_after_the_trajectory_leaves_the_trajectory(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    _disk_full_for(monkeypatch, "summary.json", "mesh.ply")
    status, stdout, err = _run(out, capsys)
    assert status == OUTPUT_FAILED_EXIT
    _check_written(out, ["trajectory.txt"])
    assert _errors(err) == [f"vkfusion: error: {name}: not written: {out / name}: {NO_SPACE}"
                            for name in ("summary.json", "mesh.ply")]
    assert not any("Traceback" in e for e in err)
    assert stdout[2:] == ["mesh: not written", f"trajectory: {out / 'trajectory.txt'}", "summary: not written"]


def test_a_disk_full_for_the_final_summary_keeps_the_first(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    _disk_full_for(monkeypatch, "summary.json", "mesh.ply", fitting={"summary.json": 1})
    status, stdout, err = _run(out, capsys)
    assert status == OUTPUT_FAILED_EXIT
    summary = _check_written(out, ["trajectory.txt", "summary.json"])
    assert summary["outputs"] == {"trajectory.txt": "written", "mesh.ply": "pending"}
    assert _errors(err) == [
        f"vkfusion: error: summary.json: not written: {out / 'summary.json'}: {NO_SPACE}; the one written before "
        f"mesh.ply is kept",
        f"vkfusion: error: mesh.ply: not written: {out / 'mesh.ply'}: {NO_SPACE}"]
    assert f"summary: {out / 'summary.json'}" in stdout and "mesh: not written" in stdout


def test_host_memory_running_out_in_the_mesh_leaves_trajectory_and_summary(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    seen, raised = [], []

    def out_of_memory():
        seen.append(json.loads((out / "summary.json").read_text()))  # written before the mesh
        try:
            np.empty(2**62, np.uint8)  # numpy's _ArrayMemoryError, as under `ulimit -v`
        except MemoryError as exc:
            raised.append(exc)
            return exc
        raise AssertionError("4 EiB were allocated")

    _mesh_step_raises(monkeypatch, out_of_memory)
    status, stdout, err = _run(out, capsys)
    assert type(raised[0]) is not MemoryError and str(raised[0]).startswith("Unable to allocate 4.00 EiB")
    _check_mesh_failed(out, status, stdout, err, f"out of host memory: {raised[0]}")
    assert len(seen) == 1 and seen[0]["outputs"] == {"trajectory.txt": "written", "mesh.ply": "pending"}
    assert seen[0]["frames"] == FRAMES and seen[0]["warnings"] == []


def test_a_file_size_limit_in_a_real_process_is_one_error_line(tmp_path):
    """No injection: the kernel refuses the mesh (RLIMIT_FSIZE, EFBIG); trajectory and summary fit."""
    out = tmp_path / "out"
    limit = 256 * 1024

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))

    done = subprocess.run([sys.executable, "-m", "vkfusion", "run", DATA, "--out", str(out), "--no-picture"],
                          capture_output=True,
                          text=True, timeout=300, preexec_fn=small_files)
    assert done.returncode == OUTPUT_FAILED_EXIT, done.stderr
    line = f"mesh.ply: not written: {out / 'mesh.ply'}: {os.strerror(errno.EFBIG)}"  # "File too large"
    assert _errors(done.stderr.splitlines()) == [f"vkfusion: error: {line}"]
    assert "Traceback" not in done.stderr
    summary = _check_written(out, ["trajectory.txt", "summary.json"])
    assert summary["warnings"] == [line]


def test_the_exit_status_is_documented_in_run_help(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"{OUTPUT_FAILED_EXIT} fused, but an output could not be written" in text
