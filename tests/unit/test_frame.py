"""vkfusion.Frame: metres given directly or computed from a 16-bit image (raw_depth_to_m)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vkfusion.frame import Frame, raw_depth_to_m


def test_raw_frame_computes_metres_with_the_invalid_rules():
    raw = np.array([[0, 1000, 2500, 65534, 65535], [400, 3001, 3000, 1, 2]], np.uint16)
    frame = Frame(3, 0.1, depth_raw=raw, depth_scale=1000.0, depth_raw_max=65534, depth_range_m=(0.5, 3.0))
    expected = raw.astype(np.float32) / np.float32(1000.0)
    expected[(raw == 0) | (raw == 65535) | (expected < 0.5) | (expected > 3.0)] = 0.0
    assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (2, 5)
    np.testing.assert_array_equal(frame.depth_m, expected)
    assert frame.depth_m[0, 2] == np.float32(2.5) and frame.depth_m[1, 2] == np.float32(3.0)
    assert frame.depth_m is frame.depth_m  # computed once


def test_default_rules_keep_every_nonzero_value():
    raw = np.array([[0, 1, 65535]], np.uint16)
    np.testing.assert_array_equal(raw_depth_to_m(raw, 5000.0), np.array([[0.0, 1 / 5000, 65535 / 5000]], np.float32))


def test_metres_frame_is_unchanged():
    depth = np.ones((2, 3), np.float32)
    frame = Frame(0, 0.0, depth)
    assert frame.depth_m is depth and frame.depth_raw is None and frame.depth_range_m == (0.0, math.inf)


@pytest.mark.parametrize("kwargs, match", [
    ({}, "depth_m or depth_raw"),
    ({"depth_raw": np.zeros((2, 2), np.float32), "depth_scale": 1.0}, "uint16"),
    ({"depth_raw": np.zeros(4, np.uint16), "depth_scale": 1.0}, "2-D"),
    ({"depth_raw": np.zeros((2, 2), np.uint16)}, "depth_scale"),
    ({"depth_raw": np.zeros((2, 2), np.uint16), "depth_scale": 0.0}, "depth_scale"),
])
def test_bad_frames_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Frame(0, 0.0, **kwargs)
