"""SUN3D sequence folders (frame-NNNNNN.{color,depth}.png + .pose.txt, intrinsics one folder up)."""
from __future__ import annotations

import numpy as np
import pytest
from data_paths import dataset
from fake_data import H, W, seven_scenes_folder, sun3d_folder
from test_loader_real import reprojection_error_m

from vkfusion import Intrinsics, loaders
from vkfusion.cli import main
from vkfusion.errors import DataError
from vkfusion.loaders import SevenScenesLoader, SUN3DLoader


def test_sun3d_folder_is_read_with_registered_colour_and_parent_intrinsics(tmp_path):
    folder = sun3d_folder(tmp_path, n=3)
    loader = loaders.open(folder)
    assert type(loader) is SUN3DLoader and loader.format_name == "sun3d"
    assert loader.intrinsics == Intrinsics(W, H, 30.0, 30.0, 15.5, 11.5)
    assert loader.intrinsics_source == str(folder.parent / "camera-intrinsics.txt")
    frames = list(loader)
    assert [round(f.timestamp_s * 30) for f in frames] == [935, 936, 937]
    assert frames[2].color.shape == (H, W, 3) and frames[2].color[0, 0, 0] == 40
    assert frames[0].depth_m[0, 1] == pytest.approx(1.501) and frames[0].depth_m[0, 0] == 0.0
    assert frames[1].T_world_cam_gt is not None


def test_sun3d_frame_without_colour_is_skipped_naming_the_image(tmp_path):
    folder = sun3d_folder(tmp_path, n=3)
    (folder / "frame-000936.color.png").unlink()
    loader = SUN3DLoader(folder)
    assert [f.index for f in loader] == [0, 2]
    assert "frame-000936.color.png: colour image missing" in loader.skipped[0][1]


def test_folder_of_sequences_lists_them(tmp_path, capsys):
    top = sun3d_folder(tmp_path).parent
    with pytest.raises(DataError, match=r"a folder of 2 sequences, not one: seq-a \(sun3d\), seq-b \(sun3d\); "
                                        r"give one of them, e\.g\. .*seq-a"):
        loaders.open(top)
    assert main(["run", str(top), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "seq-a (sun3d)" in err


def test_seven_scenes_intrinsics_in_the_parent_folder(tmp_path):
    folder = seven_scenes_folder(tmp_path, n=2, intrinsics=False)
    np.savetxt(tmp_path / "camera-intrinsics.txt", [[31.0, 0, 15.5], [0, 31.0, 11.5], [0, 0, 1]])
    assert SevenScenesLoader(folder).intrinsics.fx == 31.0
    assert type(loaders.open(folder)) is SevenScenesLoader  # no 'sun3d' in the names


def test_missing_intrinsics_says_how_to_give_them_on_the_command_line(tmp_path):
    folder = seven_scenes_folder(tmp_path, n=2, intrinsics=False)
    with pytest.raises(DataError, match=r"in this folder or its parent; give the camera with --intrinsics fx,fy,cx,cy "
                                        r".*\(7-Scenes' Kinect: --intrinsics 585,585,320,240\)"):
        SevenScenesLoader(folder)
    (tmp_path / "sun3d" / "seq").mkdir(parents=True)
    for p in folder.iterdir():
        p.rename(tmp_path / "sun3d" / "seq" / p.name)
    with pytest.raises(DataError, match=r"--intrinsics fx,fy,cx,cy \(Python: intrinsics=\(fx, fy, cx, cy\)\)$"):
        loaders.open(tmp_path / "sun3d" / "seq")


@pytest.mark.realdata
def test_sun3d_studyroom_real_data():
    folder = dataset("sun3d-studyroom-2x50") / "fragment-1-rgbd-frames"
    with loaders.open(folder, max_frames=2) as loader:
        frames = list(loader)
        assert type(loader) is SUN3DLoader and loader.depth_scale == 1000.0
        assert (loader.intrinsics.fx, loader.intrinsics.cx) == (570.342205, 320.0)
    assert all(f.color.shape == (480, 640, 3) for f in frames)
    assert 0.5 < np.median(frames[0].depth_m[frames[0].depth_m > 0]) < 6.0
    assert reprojection_error_m(frames[0], frames[1], loader.intrinsics) <= 0.02  # SUN3D poses are approximate
