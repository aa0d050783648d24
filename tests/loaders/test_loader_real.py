"""Each loader on its real data in ../shared/data: shapes, units and consistency with ground truth."""
from __future__ import annotations

import numpy as np
import pytest
from data_paths import dataset

from vkfusion import Intrinsics
from vkfusion import loaders
from vkfusion.loaders import ICLNUIMLoader, RedwoodLoader, ReplicaLoader, SevenScenesLoader, SUN3DLoader, TUMLoader

pytestmark = pytest.mark.realdata


def reprojection_error_m(frame_a, frame_b, K: Intrinsics) -> float:
    """Median |depth_b - predicted z| of frame_a's points moved by ground truth into frame_b."""
    v, u = np.nonzero(frame_a.depth_m > 0)
    z = frame_a.depth_m[v, u].astype(np.float64)
    p = np.stack([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z, np.ones_like(z)])
    q = (np.linalg.inv(frame_b.T_world_cam_gt) @ frame_a.T_world_cam_gt @ p)[:3]
    front = q[2] > 0.1
    ub = np.round(q[0, front] * K.fx / q[2, front] + K.cx).astype(int)
    vb = np.round(q[1, front] * K.fy / q[2, front] + K.cy).astype(int)
    inside = (ub >= 0) & (ub < K.width) & (vb >= 0) & (vb < K.height)
    measured = frame_b.depth_m[vb[inside], ub[inside]]
    valid = measured > 0
    assert valid.sum() > 1000, "too little overlap to compare"
    return float(np.median(np.abs(measured[valid] - q[2, front][inside][valid])))


CASES = [  # loader, folder, frame pair (i, j), expected size, depth scale
    (SevenScenesLoader, "7scenes-redkitchen", (0, 10), (640, 480), 1000.0),
    (ICLNUIMLoader, "icl-nuim-livingroom-5", (0, 2), (640, 480), 5000.0),
    (RedwoodLoader, "redwood-livingroom1-5", (0, 4), (640, 480), 1000.0),
    (ReplicaLoader, "replica-office0-4", (0, 3), (1200, 680), 6553.5),
    (TUMLoader, "tum-fr3-long-office-household-16", (3, 15), (640, 480), 5000.0),
]


@pytest.mark.parametrize("cls, name, pair, size, scale", CASES, ids=[c[1] for c in CASES])
def test_loader_on_real_data(cls, name, pair, size, scale):
    with cls(dataset(name), max_frames=pair[1] + 1) as loader:
        frames = list(loader)
        assert (loader.width, loader.height) == size
        assert loader.depth_scale == scale
        assert len(frames) == len(loader) == pair[1] + 1
        assert loader.skipped == []
    a, b = frames[pair[0]], frames[pair[1]]
    assert a.depth_m.dtype == np.float32 and a.depth_m.shape == size[::-1]
    assert 0.3 < np.median(a.depth_m[a.depth_m > 0]) < 6.0
    assert a.T_world_cam_gt.shape == (4, 4) and a.T_world_cam_gt.dtype == np.float64
    assert reprojection_error_m(a, b, loader.intrinsics) <= 0.01


def test_detect_opens_every_real_format():
    expected = {"7scenes-redkitchen": SevenScenesLoader, "icl-nuim-livingroom-5": ICLNUIMLoader,
                "redwood-livingroom1-5": RedwoodLoader, "replica-office0-4": ReplicaLoader,
                "tum-fr3-long-office-household-16": TUMLoader,
                "sun3d-studyroom-2x50/fragment-1-rgbd-frames": SUN3DLoader}
    for name, cls in expected.items():
        set_name, _, sequence = name.partition("/")
        with loaders.open(dataset(set_name) / sequence, max_frames=1) as loader:
            assert type(loader) is cls


def test_icl_nuim_needs_negative_fy():
    """Negative fy fits the ground truth on every overlapping pair; +480 is off by decimetres."""
    path = dataset("icl-nuim-livingroom-5")
    frames = list(ICLNUIMLoader(path))
    negative = ICLNUIMLoader(path).intrinsics
    assert negative.fy == -480.0
    positive = Intrinsics(640, 480, 481.2, 480.0, 319.5, 239.5)
    for i, j in [(0, 1), (0, 2), (0, 4), (1, 3), (1, 4), (3, 4)]:
        assert reprojection_error_m(frames[i], frames[j], negative) < reprojection_error_m(frames[i], frames[j], positive)
    assert reprojection_error_m(frames[0], frames[1], positive) > 0.1


def test_tum_partial_copy_preset_and_ground_truth_range():
    path = dataset("tum-fr3-long-office-household-16")
    loader = TUMLoader(path)
    assert len(loader) == 16
    assert (loader.intrinsics.fx, loader.intrinsics.fy) == (535.4, 539.2)
    frames = list(loader)
    # depth frames 0-2 precede the first ground-truth pose (t = ...980.7900), so no interpolation
    assert [f.T_world_cam_gt is None for f in frames[:4]] == [True, True, True, False]
    assert all(f.T_world_cam_gt is not None for f in frames[3:])
    assert all(f.color is not None and f.color.shape == (480, 640, 3) for f in frames)
    default = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    fr3_err = reprojection_error_m(frames[3], frames[15], loader.intrinsics)
    default_err = reprojection_error_m(frames[3], frames[15], default)
    assert fr3_err <= 0.01 and default_err <= 0.01


def test_seven_scenes_invalid_depth_and_color_option():
    path = dataset("7scenes-redkitchen")
    frame = next(iter(SevenScenesLoader(path, max_frames=1)))
    assert frame.color is None
    assert frame.depth_m.max() < 65.0
    colour = next(iter(SevenScenesLoader(path, max_frames=1, load_color=True)))
    assert colour.color.shape == (480, 640, 3)
