"""The saved-map reader (vkfusion.io.map_file.read_map_file) at the boundary: every malformed
file is a DataError naming the file and the field, checked before anything is allocated; a
mutated map file (Hypothesis, derandomized, bounded examples) raises nothing else; the CLI
answers one line, exit 2, and writes nothing.

A longer fuzzing run before a release: VKFUSION_FUZZ_EXAMPLES=20000 pytest tests/unit/test_map_file.py
"""
from __future__ import annotations

import io
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vkfusion.errors import DataError
from vkfusion.io.map_file import MAP_FORMAT_VERSION, read_map_file, saved_map_kind

FUZZ = settings(max_examples=int(os.environ.get("VKFUSION_FUZZ_EXAMPLES", "150")), derandomize=True,
                database=None, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def sparse_arrays(n: int = 3) -> dict:
    keys = np.stack([np.arange(n), np.zeros(n), -np.arange(n)], axis=1).astype(np.int32)
    return dict(map="sparse", voxel_size_m=0.01, truncation_m=0.04, max_weight=128.0, color=False,
                device_budget_bytes=0, block_keys=keys, tsdf_packed=np.zeros((n, 512), np.uint32),
                format_version=MAP_FORMAT_VERSION, fusion_T_world_cam=np.eye(4), fusion_velocity=np.eye(4),
                fusion_has_pose=True, fusion_color_frames=0)


def write(path, **arrays) -> str:
    np.savez(path, **arrays)
    return str(path)


def test_a_well_formed_map_reads_back(tmp_path):
    path = write(tmp_path / "m.npz", **sparse_arrays())
    out = read_map_file(path)
    assert out["block_keys"].shape == (3, 3) and out["tsdf_packed"].shape == (3, 512)
    meta = read_map_file(path, arrays=False)
    assert "tsdf_packed" not in meta and float(meta["voxel_size_m"]) == 0.01
    assert saved_map_kind(path) == "sparse"


@pytest.mark.parametrize("change, why", [
    (dict(voxel_size_m=np.array([0.01, 0.01])), r"voxel_size_m: shape \(2,\)"),
    (dict(fusion_T_world_cam=np.eye(3)), r"fusion_T_world_cam: shape \(3, 3\)"),
    (dict(fusion_T_world_cam=np.diag([1.0, 1.0, 2.0, 1.0])), "fusion_T_world_cam: not a rigid"),
    (dict(block_keys=np.array([[0, 0, 0], [1, 1, 1], [0, 0, 0]], np.int32)), "block_keys: a block appears more"),
    (dict(block_keys=np.zeros((3, 3), np.float32)), "block_keys: float32 data"),
    (dict(block_keys=np.array([[0, 0, 0], [1, 1, 1], [2**30, 0, -2**30]], np.int64)), "block_keys: a block coordinate beyond"),
    (dict(tsdf_packed=np.zeros((2, 512), np.uint32)), "tsdf_packed: 2 blocks where block_keys has 3"),
    (dict(voxel_size_m=-1.0), "voxel_size_m: -1.0, not a positive"),
    (dict(truncation_m=np.nan), "truncation_m: nan"),
    (dict(color=True), "color: true, but there is no color_packed"),
    (dict(map="cubes"), "map: 'cubes'"),
    (dict(format_version=MAP_FORMAT_VERSION + 1), "format_version"),
    (dict(voxel_size_m="0.01"), "voxel_size_m: <U4 data"),
])
def test_a_malformed_field_is_named(tmp_path, change, why):
    path = write(tmp_path / "m.npz", **{**sparse_arrays(), **change})
    with pytest.raises(DataError, match=why) as info:
        read_map_file(path)
    assert str(info.value).startswith(path)


def test_a_missing_field_is_named(tmp_path):
    arrays = sparse_arrays()
    del arrays["tsdf_packed"]
    with pytest.raises(DataError, match="no tsdf_packed"):
        read_map_file(write(tmp_path / "m.npz", **arrays))


def test_object_arrays_are_refused_without_unpickling(tmp_path):
    path = write(tmp_path / "m.npz", **{**sparse_arrays(), "map": np.array([{"x": 1}], dtype=object)})
    with pytest.raises(DataError, match="plain numbers and strings only"):
        read_map_file(path)


def test_a_header_claiming_more_than_the_file_holds_is_refused_before_allocating(tmp_path):
    path = tmp_path / "m.npz"
    np.savez(path, **{k: v for k, v in sparse_arrays().items() if k != "tsdf_packed"})
    header = io.BytesIO()
    np.lib.format.write_array_header_2_0(header, {"descr": "<u4", "fortran_order": False, "shape": (2**34, 512)})
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("tsdf_packed.npy", header.getvalue() + b"\0" * 64)
    with pytest.raises(DataError, match=r"tsdf_packed: its header says \(17179869184, 512\)"):
        read_map_file(path)


@pytest.mark.parametrize("content, why", [
    (b"voxel_size_m = 0.01\n", "not a saved vkfusion map"),
    (b"ply\nformat binary_little_endian 1.0\nend_header\n", "not a saved vkfusion map"),
    (b"PK\x03\x04 truncated", "not a saved vkfusion map"),
])
def test_other_files_are_not_maps(tmp_path, content, why):
    path = tmp_path / "m.npz"
    path.write_bytes(content)
    with pytest.raises(DataError, match=why) as info:
        read_map_file(path)
    assert "pickle" not in str(info.value)


def test_a_missing_file_says_so(tmp_path):
    with pytest.raises(DataError, match="no such map file"):
        read_map_file(tmp_path / "none.npz")


def _valid_bytes() -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **sparse_arrays(2))
    return buffer.getvalue()


VALID = _valid_bytes()


@FUZZ
@given(data=st.data())
def test_mutated_map_files_raise_only_data_errors(tmp_path_factory, data):
    content = bytearray(VALID)
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(content) - 1))
        content[i:i + 1] = data.draw(st.binary(min_size=1, max_size=2))
    path = tmp_path_factory.mktemp("fuzz") / "m.npz"
    path.write_bytes(bytes(content))
    try:
        read_map_file(path)
    except DataError:
        pass


def test_the_cli_answers_one_line_exit_2_and_writes_nothing(tmp_path):
    bad = write(tmp_path / "bad.npz", **{**sparse_arrays(), "fusion_T_world_cam": np.eye(3)})
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "vkfusion", "run", "synthetic:frames=2", "--load-map", bad,
                          "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2, run.stderr
    assert run.stderr.strip().count("\n") == 0 and "fusion_T_world_cam: shape (3, 3)" in run.stderr
    assert "Traceback" not in run.stderr and not out.exists()
