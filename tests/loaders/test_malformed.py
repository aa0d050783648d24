"""Malformed inputs: each raises DataError whose message names the file and the problem."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fake_data import H, W, depth_raw, redwood_folder, replica_folder, seven_scenes_folder, tum_folder, \
    write_png16
from PIL import Image

from vkfusion import loaders
from vkfusion.errors import DataError
from vkfusion.io.trajectory import read_trajectory
from vkfusion.loaders import SevenScenesLoader, TUMLoader

K_SMALL = (30, 30, 15.5, 11.5)


def _seven(tmp_path: Path, **kw) -> Path:
    return seven_scenes_folder(tmp_path, n=2, **kw)


def missing_folder(tmp_path):
    return lambda: loaders.open(tmp_path / "nope"), tmp_path / "nope", "no such file or folder"


def empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    return lambda: SevenScenesLoader(tmp_path / "empty"), tmp_path / "empty", "folder is empty"


def unknown_format(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "readme.md").write_text("hi")
    return lambda: loaders.open(tmp_path / "x"), tmp_path / "x", "unknown format (looked for"


def unknown_file(tmp_path):
    (tmp_path / "a.mp4").write_bytes(b"0")
    return lambda: loaders.open(tmp_path / "a.mp4"), tmp_path / "a.mp4", "unknown format"


def _first_depth(folder: Path) -> Path:
    return folder / "frame-000000.depth.png"


def unreadable_png(tmp_path):
    folder = _seven(tmp_path)
    _first_depth(folder).write_bytes(b"not an image at all")
    return lambda: SevenScenesLoader(folder), _first_depth(folder), "not a readable image"


def truncated_png(tmp_path):
    folder = _seven(tmp_path)
    data = _first_depth(folder).read_bytes()
    _first_depth(folder).write_bytes(data[: len(data) // 2])
    return lambda: SevenScenesLoader(folder), _first_depth(folder), "truncated"


def eight_bit_depth(tmp_path):
    folder = _seven(tmp_path)
    Image.fromarray(np.full((H, W), 100, np.uint8)).save(_first_depth(folder))
    return lambda: SevenScenesLoader(folder), _first_depth(folder), "8-bit image"


def rgb_as_depth(tmp_path):
    folder = _seven(tmp_path)
    Image.fromarray(np.full((H, W, 3), 100, np.uint8)).save(_first_depth(folder))
    return lambda: SevenScenesLoader(folder), _first_depth(folder), "colour or multi-channel image (mode RGB)"


def different_size_stop(tmp_path):
    folder = _seven(tmp_path)
    write_png16(folder / "frame-000001.depth.png", depth_raw(1500, shape=(H, W + 4)))
    return (lambda: list(SevenScenesLoader(folder, on_bad_frame="stop")), folder / "frame-000001.depth.png",
            "depth image is 36x24, expected 32x24")


def missing_intrinsics(tmp_path):
    folder = _seven(tmp_path, intrinsics=False)
    return lambda: SevenScenesLoader(folder), folder / "camera-intrinsics.txt", "missing camera intrinsics"


def k_does_not_fit(tmp_path):
    folder = _seven(tmp_path)
    np.savetxt(folder / "camera-intrinsics.txt", [[30.0, 0, 320], [0, 30.0, 240], [0, 0, 1]])
    return lambda: SevenScenesLoader(folder), folder / "camera-intrinsics.txt", "principal point"


def k_not_3x3(tmp_path):
    folder = _seven(tmp_path)
    (folder / "camera-intrinsics.txt").write_text("30 0 15.5\n0 30 11.5\n")
    return lambda: SevenScenesLoader(folder), folder / "camera-intrinsics.txt", "3x3 camera matrix"


def non_rigid_pose_file(tmp_path):
    folder = _seven(tmp_path)
    np.savetxt(folder / "frame-000000.pose.txt", np.diag([2.0, 1, 1, 1]))
    return lambda: SevenScenesLoader(folder), folder / "frame-000000.pose.txt", "not a proper rotation"


def pose_file_too_few_numbers(tmp_path):
    folder = _seven(tmp_path)
    (folder / "frame-000000.pose.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1\n0 0 0 1\n")
    return lambda: SevenScenesLoader(folder), folder / "frame-000000.pose.txt", "4x4 matrix"


def tum_gt_too_few_numbers(tmp_path):
    folder = tum_folder(tmp_path)
    with open(folder / "groundtruth.txt", "a") as f:
        f.write("200.0 1 2 3 0 0 0\n")
    return (lambda: TUMLoader(folder, intrinsics=K_SMALL), folder / "groundtruth.txt",
            "line 16: expected 8 numbers")


def tum_gt_non_numeric(tmp_path):
    folder = tum_folder(tmp_path)
    text = (folder / "groundtruth.txt").read_text().splitlines()
    text[2] = text[2].replace(text[2].split()[3], "abc")
    (folder / "groundtruth.txt").write_text("\n".join(text) + "\n")
    return lambda: TUMLoader(folder, intrinsics=K_SMALL), folder / "groundtruth.txt", "line 3: non-numeric"


def tum_bad_quaternion(tmp_path):
    path = tmp_path / "traj.txt"
    path.write_text("1.0 0 0 0 0 0 0 0.5\n")
    return lambda: read_trajectory(path), path, "quaternion"


def tum_list_bad_line(tmp_path):
    folder = tum_folder(tmp_path)
    with open(folder / "depth.txt", "a") as f:
        f.write("100.5\n")
    return lambda: TUMLoader(folder, intrinsics=K_SMALL), folder / "depth.txt", "expected 'timestamp filename'"


def tum_no_listed_file_exists(tmp_path):
    folder = tum_folder(tmp_path)
    (folder / "depth.txt").write_text("1.0 depth/missing.png\n")
    return lambda: TUMLoader(folder), folder / "depth.txt", "none of the 1 listed images exist"


def tum_preset_wrong_size(tmp_path):
    folder = tum_folder(tmp_path)
    return lambda: TUMLoader(folder), "TUM fr1 preset", "intrinsics are for a 640x480 image but the depth images are 32x24"


def bad_json(tmp_path):
    folder = redwood_folder(tmp_path)
    (folder / "camera_primesense.json").write_text('{"width": 32,, }')
    return lambda: loaders.open(folder), folder / "camera_primesense.json", "invalid JSON at line 1"


def json_missing_key(tmp_path):
    folder = replica_folder(tmp_path)
    (folder / "cam_params.json").write_text('{"camera": {"w": 32, "h": 24, "fx": 30}}')
    return lambda: loaders.open(folder), folder / "cam_params.json", "missing key 'fy'"


def log_truncated(tmp_path):
    folder = redwood_folder(tmp_path)
    lines = (folder / "trajectory.log").read_text().splitlines()
    (folder / "trajectory.log").write_text("\n".join(lines[:-2]) + "\n")
    return lambda: loaders.open(folder), folder / "trajectory.log", "not followed by four matrix rows"


def matrix_line_short(tmp_path):
    folder = replica_folder(tmp_path)
    with open(folder / "room0" / "traj.txt", "a") as f:
        f.write("1 0 0 0 0 1 0 0 0 0 1 0\n")
    return lambda: loaders.open(folder), folder / "room0" / "traj.txt", "line 4: expected 16 numbers"


def unrecognised_trajectory(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("1 2 3 4 5\n")
    return lambda: read_trajectory(path), path, "unrecognised trajectory format, 5 numbers"


def empty_trajectory(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("# nothing\n")
    return lambda: read_trajectory(path), path, "no poses in file"


def realsense_missing_recording(tmp_path):
    pytest.importorskip("pyrealsense2", reason="pyrealsense2 not installed")
    return lambda: loaders.open(tmp_path / "rec.db3"), tmp_path / "rec.db3", "no such file or folder"


def start_past_end(tmp_path):
    folder = _seven(tmp_path)
    return lambda: SevenScenesLoader(folder, start=5), folder, "no frames selected: start=5"


CASES = [missing_folder, empty_folder, unknown_format, unknown_file, unreadable_png, truncated_png, eight_bit_depth,
         rgb_as_depth, different_size_stop, missing_intrinsics, k_does_not_fit, k_not_3x3, non_rigid_pose_file,
         pose_file_too_few_numbers, tum_gt_too_few_numbers, tum_gt_non_numeric, tum_bad_quaternion,
         tum_list_bad_line, tum_no_listed_file_exists, tum_preset_wrong_size, bad_json, json_missing_key,
         log_truncated, matrix_line_short, unrecognised_trajectory, empty_trajectory, realsense_missing_recording,
         start_past_end]


@pytest.mark.parametrize("make", CASES, ids=[c.__name__ for c in CASES])
def test_malformed_input_raises_data_error(tmp_path, make):
    action, path, problem = make(tmp_path)
    with pytest.raises(DataError) as info:
        action()
    error = info.value
    assert error.path == str(path)
    assert problem in error.problem
    assert str(error) == f"{path}: {error.problem}"
    assert "\n" not in str(error)


def test_data_error_without_path():
    error = DataError(None, "something is wrong")
    assert str(error) == "something is wrong" and isinstance(error, ValueError) and error.path is None
