"""shaders/depth_convert.comp (raw uint16 -> metres on the GPU) against the numpy reference."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import Intrinsics, SurfaceMeasurement
from vkfusion.reference import surface_measurement as ref

SCALE = 5000.0  # raw units per metre (TUM RGB-D)


def _intrinsics(width: int, height: int) -> Intrinsics:
    return Intrinsics(width, height, 525.0, 525.0, (width - 1) / 2, (height - 1) / 2)


def _raw(height: int, width: int, seed: int) -> np.ndarray:
    return np.round(ref.smooth_scene_depth_m(height, width, seed) * SCALE).astype(np.uint16)


@pytest.mark.parametrize("width,height", [(1, 1), (5, 3), (17, 13), (640, 480)])
def test_convert_matches_reference(ctx, width, height):
    sm = SurfaceMeasurement(_intrinsics(width, height), levels=1, device=ctx)
    raw = _raw(height, width, seed=width)
    sm.measure_raw(raw, SCALE, depth_min_m=0.8, depth_max_m=2.0)
    expected = ref.depth_convert(raw, SCALE, 0.8, 2.0)
    # exact: one correctly rounded float32 multiply by the same float32 1/scale on both sides
    np.testing.assert_array_equal(sm.raw_depth_m(), expected)


def test_range_clamp_and_zero(ctx):
    sm = SurfaceMeasurement(_intrinsics(6, 1), levels=1, device=ctx)
    raw = np.array([[0, 1000, 5000, 20000, 25001, 65535]], np.uint16)
    out = sm.measure_raw(raw, SCALE, 0.5, 5.0)  # (min, max) like every layer
    inv = np.float32(1.0) / np.float32(SCALE)
    expected = np.array([[0.0, 0.0, 5000 * inv, 20000 * inv, 0.0, 0.0]], np.float32)
    # exact: same float32 arithmetic; 0.2 m < min, 5.0002 m and 13.1 m > max, raw 0 invalid
    np.testing.assert_array_equal(sm.raw_depth_m(), expected)
    assert out[0]["depth_m"][0, 0] == 0.0 and out[0]["depth_m"][0, 4] == 0.0


def test_all_beyond_range_is_all_invalid(ctx):
    sm = SurfaceMeasurement(_intrinsics(9, 7), levels=2, device=ctx)
    raw = np.full((7, 9), 60000, np.uint16)
    levels = sm.measure_raw(raw, SCALE, 0.0, 4.0)
    assert not np.any(sm.raw_depth_m())
    for level in levels:
        assert not np.any(level["depth_m"])
        assert np.all(np.isnan(level["vertex_map"])) and np.all(np.isnan(level["normal_map"]))


def test_raw_path_equals_metres_path(ctx):
    sm = SurfaceMeasurement(_intrinsics(33, 21), levels=2, device=ctx)
    raw = _raw(21, 33, seed=3)
    from_raw = sm.measure_raw(raw, SCALE, 0.0, 10.0)
    from_m = sm.measure(ref.depth_convert(raw, SCALE, 0.0, 10.0))
    for a, b in zip(from_raw, from_m):
        for key in a:  # identical inputs to identical kernels: bit-exact
            np.testing.assert_array_equal(a[key], b[key])


def test_bad_raw_arguments_are_value_errors(ctx):
    sm = SurfaceMeasurement(_intrinsics(4, 3), levels=1, device=ctx)
    good = np.ones((3, 4), np.uint16)
    with pytest.raises(ValueError, match="depth_raw"):
        sm.measure_raw(good.astype(np.int32), SCALE, 0.0, 5.0)
    with pytest.raises(ValueError, match="depth_raw"):
        sm.measure_raw(np.ones((4, 3), np.uint16), SCALE, 0.0, 5.0)
    with pytest.raises(ValueError, match="depth_scale"):
        sm.measure_raw(good, 0.0, 0.0, 5.0)
    with pytest.raises(ValueError, match="depth_max_m"):
        sm.measure_raw(good, SCALE, 0.0, float("nan"))
    with pytest.raises(ValueError, match="depth_min_m"):
        sm.measure_raw(good, SCALE, 6.0, 5.0)
