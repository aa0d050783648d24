"""Loaders on small data sets written into tmp_path: options, bad frames, warnings, detection."""
from __future__ import annotations

import logging
import types

import numpy as np
import pytest
from fake_data import H, W, depth_raw, icl_folder, poses, redwood_folder, replica_folder, seven_scenes_folder, \
    sun3d_folder, tum_folder, write_png16, write_rgb

from vkfusion import Intrinsics, loaders
from vkfusion.errors import DataError, DataWarning
from vkfusion.loaders import ICLNUIMLoader, RedwoodLoader, ReplicaLoader, SevenScenesLoader, SUN3DLoader, \
    SyntheticLoader, TUMLoader


def test_tum_frames_units_color_and_interpolated_gt(tmp_path):
    loader = TUMLoader(tum_folder(tmp_path, n=4), intrinsics=(30, 30, 15.5, 11.5))
    assert loader.intrinsics == Intrinsics(W, H, 30, 30, 15.5, 11.5)
    frames = list(loader)
    assert len(frames) == 4
    f = frames[1]
    assert f.depth_m.dtype == np.float32 and f.depth_m[0, 0] == 0.0
    assert f.depth_m[0, 1] == pytest.approx((5100 + 1) / 5000.0)
    assert f.color.shape == (H, W, 3) and f.color[0, 0, 0] == 10
    assert f.T_world_cam_gt is not None and f.timestamp_s == pytest.approx(100 + 1 / 30)


def test_tum_preset_from_folder_name(tmp_path):
    fr1 = TUMLoader(tum_folder(tmp_path, name="rgbd_dataset_freiburg1_xyz"), intrinsics=(30, 30, 15.5, 11.5))
    assert fr1.intrinsics.fx == 30
    from vkfusion.loaders.tum import preset_for
    assert preset_for("rgbd_dataset_freiburg2_desk").fx == 520.9
    assert preset_for("tum-fr3-long-office").fx == 535.4
    assert preset_for("my_office").fx == 525.0


def test_tum_partial_copy_uses_existing_files(tmp_path):
    folder = tum_folder(tmp_path, n=4)
    with open(folder / "depth.txt", "a") as f:
        f.write("101.000000 depth/101.000000.png\n")
    assert len(TUMLoader(folder, intrinsics=(30, 30, 15.5, 11.5))) == 4


@pytest.mark.parametrize("kwargs, indices", [
    ({}, [0, 1, 2, 3, 4, 5]), ({"stride": 2}, [0, 2, 4]), ({"start": 1, "stride": 2}, [1, 3, 5]),
    ({"max_frames": 2, "start": 3}, [3, 4]),
])
def test_selection_options(tmp_path, kwargs, indices):
    loader = SevenScenesLoader(seven_scenes_folder(tmp_path, n=6), **kwargs)
    assert len(loader) == len(indices)
    assert [f.index for f in loader] == indices


def test_depth_clamp_and_overrides(tmp_path):
    folder = seven_scenes_folder(tmp_path, n=1)
    frame = next(iter(SevenScenesLoader(folder, depth_min_m=1.52, depth_max_m=1.54)))
    valid = frame.depth_m[frame.depth_m > 0]
    assert valid.min() >= 1.52 and valid.max() <= 1.54 and (frame.depth_m == 0).sum() > 1
    scaled = SevenScenesLoader(folder, depth_scale=500.0)
    assert scaled.depth_scale == 500.0 and next(iter(scaled)).depth_m[0, 1] == pytest.approx(1501 / 500)
    other = SevenScenesLoader(folder, intrinsics=Intrinsics(W, H, 40, 40, 16, 12))
    assert other.intrinsics.fx == 40


def test_seven_scenes_65535_is_invalid(tmp_path):
    folder = seven_scenes_folder(tmp_path, n=1)
    raw = depth_raw(1500)
    raw[2, 2] = 65535
    write_png16(folder / "frame-000000.depth.png", raw)
    assert next(iter(SevenScenesLoader(folder))).depth_m[2, 2] == 0.0


@pytest.mark.parametrize("cls, make", [(RedwoodLoader, redwood_folder), (ICLNUIMLoader, icl_folder),
                                       (ReplicaLoader, replica_folder)])
def test_other_formats_load_and_match_ground_truth(tmp_path, cls, make):
    kwargs = {"intrinsics": (30, -30, 15.5, 11.5)} if cls is ICLNUIMLoader else {}
    with loaders.open(make(tmp_path, 3), **kwargs) as loader:
        assert type(loader) is cls and len(loader) == 3
        frames = list(loader)
    np.testing.assert_allclose(frames[2].T_world_cam_gt, poses(3)[2], atol=1e-6)
    assert frames[0].color.shape == (H, W, 3)


def _break_middle_frame(tmp_path):
    folder = seven_scenes_folder(tmp_path, n=3)
    (folder / "frame-000001.depth.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    return folder


def test_bad_middle_frame_is_skipped_and_logged(tmp_path, caplog):
    loader = SevenScenesLoader(_break_middle_frame(tmp_path))
    with caplog.at_level(logging.WARNING, logger="vkfusion.loaders"):
        assert [f.index for f in loader] == [0, 2]
    assert loader.skipped[0][0] == 1 and "frame-000001.depth.png" in loader.skipped[0][1]
    assert "frame-000001.depth.png" in caplog.text


def test_bad_middle_frame_stops_when_asked(tmp_path):
    loader = SevenScenesLoader(_break_middle_frame(tmp_path), on_bad_frame="stop")
    with pytest.raises(DataError, match="frame-000001.depth.png"):
        list(loader)


def test_wrong_size_middle_frame_is_skipped(tmp_path):
    folder = seven_scenes_folder(tmp_path, n=3)
    write_png16(folder / "frame-000002.depth.png", depth_raw(1500, shape=(H + 2, W)))
    loader = SevenScenesLoader(folder)
    assert [f.index for f in loader] == [0, 1]
    assert "expected 32x24" in loader.skipped[0][1]


def test_absurd_depth_scale_warns(tmp_path):
    with pytest.warns(DataWarning, match="median depth"):
        SevenScenesLoader(seven_scenes_folder(tmp_path, n=1), depth_scale=10.0)


@pytest.mark.parametrize("kwargs", [{"stride": 0}, {"start": -1}, {"max_frames": 0}, {"on_bad_frame": "ignore"},
                                    {"depth_min_m": 2.0, "depth_max_m": 1.0}])
def test_bad_options_raise_value_error(tmp_path, kwargs):
    with pytest.raises(ValueError):
        SevenScenesLoader(seven_scenes_folder(tmp_path, n=1), **kwargs)


class FakeSequence:
    """Stands in for vkfusion.synthetic.SyntheticSequence (same API)."""

    def __init__(self, n_frames, width, height, seed, **options):
        self.n, self.options = n_frames, options
        self.intrinsics = Intrinsics(width, height, float(width), float(width), (width - 1) / 2, (height - 1) / 2)
        self.shape = (height, width)

    def __len__(self):
        return self.n

    def frame(self, i):
        depth = np.full(self.shape, 1.0 + 0.1 * i, np.float32)
        return depth, np.zeros((*self.shape, 3), np.uint8), poses(i + 1)[i], i / 30


@pytest.fixture
def fake_synthetic(monkeypatch):
    module = types.ModuleType("vkfusion.synthetic")
    module.SyntheticSequence = FakeSequence
    monkeypatch.setitem(__import__("sys").modules, "vkfusion.synthetic", module)
    return module


def test_synthetic_loader_wraps_sequence(fake_synthetic):
    loader = SyntheticLoader(n_frames=5, width=W, height=H, seed=1, noise=0.5, max_frames=3, depth_max_m=1.15)
    assert len(loader) == 3 and loader.sequence.options == {"noise": 0.5} and loader.depth_scale == 1.0
    frames = list(loader)
    assert frames[1].depth_m[0, 0] == pytest.approx(1.1) and frames[2].depth_m.max() == 0.0
    np.testing.assert_allclose(frames[2].T_world_cam_gt, poses(3)[2])


def test_open_synthetic_pseudo_path(fake_synthetic):
    loader = loaders.open("synthetic:seed=3,frames=7,width=32,height=24")
    assert isinstance(loader, SyntheticLoader) and len(loader) == 7
    assert len(loaders.open("synthetic", max_frames=2)) == 2


def test_unregistered_colour_is_fused_but_not_tracked_on(tmp_path):
    """7-Scenes colour comes from another camera: loaded on request, its frames say so (SUN3D's say
    it is registered), and KinectFusion fuses such colour as texture without giving it to ICP's
    photometric term (a synthetic orbit, whose colour is registered, run both ways)."""
    from vkfusion import Frame, KinectFusion
    from vkfusion.synthetic.sequence import fast_motion_sequence
    from vkfusion.synthetic.trajectory import fast_orbit

    seven = seven_scenes_folder(tmp_path / "7s", n=2)
    for i in range(2):
        write_rgb(seven / f"frame-{i:06d}.color.png", value=40 * i)
    assert [f.color_registered for f in SevenScenesLoader(seven, load_color=True)] == [False, False]
    assert [f.color_registered for f in SUN3DLoader(sun3d_folder(tmp_path / "sun3d", n=2))] == [True, True]
    seq = fast_motion_sequence(fast_orbit(3), width=160, height=120, seed=1)
    frames = list(seq)
    for registered in (True, False):
        fusion = KinectFusion(seq.intrinsics)
        results = [fusion.process(Frame(f.index, f.timestamp_s, f.depth_m, f.color, f.T_world_cam_gt,
                                        color_registered=registered)) for f in frames]
        assert fusion.color_frames == 3 and all(r.tracked for r in results)
        assert (min(r.photometric_pixels for r in results[1:]) > 0) == registered
