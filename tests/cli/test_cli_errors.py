"""Bad input on the command line: one line on stderr naming the file and the problem, exit 2."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fake_data import H, W, depth_raw, redwood_folder, replica_folder, seven_scenes_folder, tum_folder, write_png16
from PIL import Image

from vkfusion.cli import main

K_SMALL = "30,30,15.5,11.5"


def _seven(tmp: Path, **kw) -> Path:
    return seven_scenes_folder(tmp, n=2, **kw)


def _depth0(folder: Path) -> Path:
    return folder / "frame-000000.depth.png"


def _run(folder, *extra):
    return ["run", str(folder), "--out", "OUT", *extra]


def c_missing_folder(t):
    return _run(t / "nope"), t / "nope", "no such file or folder"


def c_empty_folder(t):
    (t / "empty").mkdir()
    return _run(t / "empty"), t / "empty", "unknown format"


def c_unknown_format(t):
    (t / "x").mkdir()
    (t / "x" / "readme.md").write_text("hi")
    return _run(t / "x"), t / "x", "unknown format"


def c_unknown_file(t):
    (t / "a.mp4").write_bytes(b"0")
    return _run(t / "a.mp4"), t / "a.mp4", "unknown format"


def c_unreadable_png(t):
    f = _seven(t)
    _depth0(f).write_bytes(b"not an image")
    return _run(f), _depth0(f), "not a readable image"


def c_truncated_png(t):
    f = _seven(t)
    data = _depth0(f).read_bytes()
    _depth0(f).write_bytes(data[: len(data) // 2])
    return _run(f), _depth0(f), "truncated"


def c_eight_bit_depth(t):
    f = _seven(t)
    Image.fromarray(np.full((H, W), 100, np.uint8)).save(_depth0(f))
    return _run(f), _depth0(f), "8-bit image"


def c_rgb_as_depth(t):
    f = _seven(t)
    Image.fromarray(np.full((H, W, 3), 100, np.uint8)).save(_depth0(f))
    return _run(f), _depth0(f), "colour or multi-channel image"


def c_missing_intrinsics(t):
    f = _seven(t, intrinsics=False)
    return _run(f), f / "camera-intrinsics.txt", "missing camera intrinsics"


def c_k_does_not_fit(t):
    f = _seven(t)
    np.savetxt(f / "camera-intrinsics.txt", [[30.0, 0, 320], [0, 30.0, 240], [0, 0, 1]])
    return _run(f), f / "camera-intrinsics.txt", "principal point"


def c_intrinsics_flag_does_not_fit(t):
    f = _seven(t)
    return _run(f, "--intrinsics", "30,30,400,11.5"), "", "principal point"


def c_non_rigid_pose(t):
    f = _seven(t)
    np.savetxt(f / "frame-000000.pose.txt", np.diag([2.0, 1, 1, 1]))
    return _run(f), f / "frame-000000.pose.txt", "not a proper rotation"


def c_pose_too_few_numbers(t):
    f = _seven(t)
    (f / "frame-000000.pose.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1\n0 0 0 1\n")
    return _run(f), f / "frame-000000.pose.txt", "4x4 matrix"


def c_tum_gt_short_line(t):
    f = tum_folder(t)
    with open(f / "groundtruth.txt", "a") as fh:
        fh.write("200.0 1 2 3 0 0 0\n")
    return _run(f, "--intrinsics", K_SMALL), f / "groundtruth.txt", "expected 8 numbers"


def c_tum_gt_non_numeric(t):
    f = tum_folder(t)
    text = (f / "groundtruth.txt").read_text().splitlines()
    text[2] = text[2].replace(text[2].split()[3], "abc")
    (f / "groundtruth.txt").write_text("\n".join(text) + "\n")
    return _run(f, "--intrinsics", K_SMALL), f / "groundtruth.txt", "non-numeric"


def c_tum_list_bad_line(t):
    f = tum_folder(t)
    with open(f / "depth.txt", "a") as fh:
        fh.write("100.5\n")
    return _run(f, "--intrinsics", K_SMALL), f / "depth.txt", "expected 'timestamp filename'"


def c_tum_preset_wrong_size(t):
    f = tum_folder(t)
    return _run(f), "TUM fr1 preset", "intrinsics are for a 640x480 image"


def c_bad_json(t):
    f = redwood_folder(t)
    (f / "camera_primesense.json").write_text('{"width": 32,, }')
    return _run(f), f / "camera_primesense.json", "invalid JSON"


def c_json_missing_key(t):
    f = replica_folder(t)
    (f / "cam_params.json").write_text('{"camera": {"w": 32, "h": 24, "fx": 30}}')
    return _run(f), f / "cam_params.json", "missing key 'fy'"


def c_log_truncated(t):
    f = redwood_folder(t)
    lines = (f / "trajectory.log").read_text().splitlines()
    (f / "trajectory.log").write_text("\n".join(lines[:-2]) + "\n")
    return _run(f), f / "trajectory.log", "not followed by four matrix rows"


def c_start_past_end(t):
    f = _seven(t)
    return _run(f, "--start", "5"), f, "no frames selected"


def c_eval_bad_quaternion(t):
    p = t / "traj.txt"
    p.write_text("1.0 0 0 0 0 0 0 0.5\n")
    return ["eval", "--gt", str(p), str(p)], p, "quaternion"


def c_eval_empty(t):
    p = t / "t.txt"
    p.write_text("# nothing\n")
    return ["eval", "--gt", str(p), str(p)], p, "no poses in file"


def c_eval_unrecognised(t):
    p = t / "t.txt"
    p.write_text("1 2 3 4 5\n")
    return ["eval", "--gt", str(p), str(p)], p, "unrecognised trajectory format"


def c_inconsistent_volume(t):
    f = _seven(t)
    return _run(f, "--map", "dense", "--resolution", "64", "--volume-size", "2", "--voxel-size", "0.5"), "", "disagree"


def c_non_cubic_voxels(t):
    f = _seven(t)
    return _run(f, "--map", "dense", "--resolution", "64,64,32", "--volume-size", "2"), "", "cubic"


def c_volume_flags_with_sparse_map(t):
    f = _seven(t)
    return _run(f, "--resolution", "64"), "", "--resolution applies to --map dense only"


def c_non_cubic_size_alone(t):
    f = _seven(t)
    return _run(f, "--map", "dense", "--volume-size", "4,3,4"), "", "give --voxel-size too"



def c_synthetic_unknown_option(t):
    return ["run", "synthetic:foo=3", "--out", "OUT"], "synthetic:foo=3", \
        "unknown synthetic option 'foo'; known: frames"


def c_synthetic_non_integer(t):
    return ["run", "synthetic:frames=abc", "--out", "OUT"], "synthetic:frames=abc", \
        "synthetic option frames must be an integer, got 'abc'"


def c_synthetic_bad_noise(t):
    return ["run", "synthetic:noise=3", "--out", "OUT"], "synthetic:noise=3", "synthetic option noise must be on or off"


def c_out_is_a_file(t):
    (t / "taken").write_text("x")
    return ["run", "synthetic:frames=2,width=96,height=72", "--out", str(t / "taken")], t / "taken", \
        "exists and is not a folder"


def c_out_under_a_file(t):
    (t / "taken").write_text("x")
    return ["run", "synthetic:frames=2,width=96,height=72", "--out", str(t / "taken" / "out")], t / "taken", \
        "exists and is not a folder"


def c_bad_device(t):
    f = _seven(t)
    return _run(f, "--device", "no-such-gpu"), "", "no-such-gpu"


SYNTHETIC = "synthetic:frames=2,width=96,height=72"


def c_save_map_into_a_missing_folder(t):
    return ["run", SYNTHETIC, "--out", "OUT", "--save-map", str(t / "nope" / "m.npz")], t / "nope", "no folder"


def c_log_into_a_missing_folder(t):
    return ["run", SYNTHETIC, "--out", "OUT", "--log", str(t / "nope" / "f.csv")], t / "nope", "no folder"


def c_save_map_over_another_file(t):
    (t / "mine.ply").write_text("ply\n")
    return ["run", SYNTHETIC, "--out", "OUT", "--save-map", str(t / "mine.ply")], t / "mine.ply", \
        "exists and is not a saved vkfusion map"


def c_log_over_a_run_output(t):
    return ["run", SYNTHETIC, "--out", "OUT", "--log", str(t / "out" / "summary.json")], t / "out", \
        "the run writes its own summary.json"


def c_load_map_of_a_toml(t):
    (t / "c.toml").write_text("voxel_size_m = 0.01\n")
    return ["run", SYNTHETIC, "--out", "OUT", "--load-map", str(t / "c.toml")], t / "c.toml", \
        "not a saved vkfusion map"


def c_load_map_missing(t):
    return ["run", SYNTHETIC, "--out", "OUT", "--load-map", str(t / "none.npz")], t / "none.npz", "no such map file"


def c_config_of_the_wrong_type(t):
    (t / "c.toml").write_text('[relocalisation]\nenabled = "no"\n')
    return ["run", SYNTHETIC, "--out", "OUT", "--config", str(t / "c.toml")], t / "c.toml", \
        "relocalisation.enabled must be true or false"


CASES = [c_missing_folder, c_empty_folder, c_unknown_format, c_unknown_file, c_unreadable_png, c_truncated_png,
         c_eight_bit_depth, c_rgb_as_depth, c_missing_intrinsics, c_k_does_not_fit,
         c_intrinsics_flag_does_not_fit, c_non_rigid_pose, c_pose_too_few_numbers, c_tum_gt_short_line,
         c_tum_gt_non_numeric, c_tum_list_bad_line, c_tum_preset_wrong_size, c_bad_json, c_json_missing_key,
         c_log_truncated, c_start_past_end, c_eval_bad_quaternion, c_eval_empty, c_eval_unrecognised,
         c_inconsistent_volume, c_non_cubic_voxels, c_volume_flags_with_sparse_map, c_non_cubic_size_alone,
         c_synthetic_unknown_option, c_synthetic_non_integer, c_synthetic_bad_noise, c_out_is_a_file,
         c_out_under_a_file, c_bad_device, c_save_map_into_a_missing_folder, c_log_into_a_missing_folder,
         c_save_map_over_another_file, c_log_over_a_run_output, c_load_map_of_a_toml, c_load_map_missing,
         c_config_of_the_wrong_type]


@pytest.mark.parametrize("make", CASES, ids=[c.__name__[2:] for c in CASES])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, make):
    argv, path, message = make(tmp_path)
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vkfusion: error: "), err
    assert "Traceback" not in err and "pickle" not in err
    assert message in err and str(path) in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())  # nothing written


def test_real_process_exit_status_and_message(tmp_path):
    argv, path, message = c_truncated_png(tmp_path)
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    out = subprocess.run([sys.executable, "-m", "vkfusion", *argv], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [out.stderr.strip()] and message in out.stderr and str(path) in out.stderr


def test_viewer_without_moderngl_says_what_to_install(tmp_path):
    code = ("import sys; sys.modules['moderngl'] = None; from vkfusion.cli import main; "
            f"sys.exit(main(['view', 'synthetic:frames=2,width=96,height=72', '--headless', "
            f"'--save', {str(tmp_path)!r}]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [out.stderr.strip()]
    assert "vkfusion view needs moderngl (a dependency of vkfusion: pip install moderngl" in out.stderr


def test_viewer_packages_are_ordinary_dependencies():
    import tomllib

    from data_paths import REPO_ROOT

    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
    names = {d.split(">")[0].split("=")[0].strip() for d in project["dependencies"]}
    assert {"glfw", "moderngl"} <= names


def test_os_errors_are_one_line_naming_the_path():
    from vkfusion.errors import error_line

    assert error_line(FileExistsError(17, "File exists", "/x/y")) == "/x/y: File exists"
    assert error_line(PermissionError(13, "Permission denied", "/a", None, "/b")) == "/a -> /b: Permission denied"


def test_eval_plot_into_a_missing_folder_still_prints_the_json(tmp_path, capsys):
    traj = tmp_path / "t.txt"
    traj.write_text("".join(f"{i / 30:.6f} {i * 0.01} 0 0 0 0 0 1\n" for i in range(10)))
    plot = tmp_path / "missing_dir" / "x.png"
    assert main(["eval", "--gt", str(traj), str(traj), "--plot", str(plot)]) == 2
    out = capsys.readouterr()
    result = json.loads(out.out)
    assert result["ate"]["pairs"] == 10 and result["plot"] is None
    assert out.err == f"vkfusion: error: {plot}: cannot write: folder {plot.parent} does not exist\n"
    assert result["plot_error"] == out.err[len("vkfusion: error: "):].strip()
