"""KinectFusion on 16-bit frames (uploaded raw, converted on the GPU) equals the metres path."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import KinectFusion
from vkfusion.eval.scene_volume import room_volume_in_first_camera
from vkfusion.frame import Frame
from vkfusion.loaders import SyntheticLoader

pytestmark = pytest.mark.e2e

SCALE = 1000.0  # raw units per metre


def _frame_pairs(n: int):
    loader = SyntheticLoader(n_frames=n, width=160, height=120, seed=2)
    config = room_volume_in_first_camera(loader.sequence, resolution=128).with_(depth_max_m=3.0)
    pairs = []
    for f in loader:
        raw = np.where(f.depth_m > 0, np.round(f.depth_m * SCALE), 0).clip(0, 65534).astype(np.uint16)
        raw[0, :8] = 65535  # "no measurement" marks
        as_raw = Frame(f.index, f.timestamp_s, depth_raw=raw, depth_scale=SCALE, depth_raw_max=65534,
                       depth_range_m=(0.3, 5.0))
        pairs.append((as_raw, Frame(f.index, f.timestamp_s, as_raw.depth_m.copy())))
    return loader, config, pairs


def test_gpu_conversion_matches_the_frame_metres_and_the_config_range():
    loader, config, pairs = _frame_pairs(1)
    fusion = KinectFusion(loader.intrinsics, config)
    raw_frame, _ = pairs[0]
    fusion.process(raw_frame)
    gpu = fusion._measure.raw_depth_m()
    host = raw_frame.depth_m.copy()
    host[(host < config.depth_min_m) | (host > config.depth_max_m)] = 0.0
    assert np.array_equal(gpu > 0, host > 0)
    # one float32 multiply by 1/scale on the GPU against a float32 division on the host
    np.testing.assert_allclose(gpu, host, rtol=2 ** -23, atol=0)
    assert np.all(gpu[0, :8] == 0.0) and host.max() <= 3.0


def test_tracking_on_raw_frames_matches_metres_frames():
    loader, config, pairs = _frame_pairs(12)
    raw_run, metres_run = KinectFusion(loader.intrinsics, config), KinectFusion(loader.intrinsics, config)
    for raw_frame, metres_frame in pairs:
        a, b = raw_run.process(raw_frame), metres_run.process(metres_frame)
        assert a.tracked and b.tracked
        # ICP stops once an update is below 1e-4 (m, rad): float32-rounding differences of the
        # input move each pose by about that much
        np.testing.assert_allclose(a.T_world_cam, b.T_world_cam, atol=5e-4)
