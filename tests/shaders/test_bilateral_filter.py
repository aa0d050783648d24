"""shaders/bilateral_filter.comp against the float64 numpy reference, and input validation."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import Intrinsics, SurfaceMeasurement
from vkfusion.reference import surface_measurement as ref

TOL_M = 1e-5  # float32 sums of 49 terms and the polynomial exp vs float64 exp


def _intrinsics(width: int, height: int) -> Intrinsics:
    return Intrinsics(width, height, 525.0, 525.0, (width - 1) / 2, (height - 1) / 2)


def _filtered(ctx, depth_m: np.ndarray, **params) -> np.ndarray:
    h, w = depth_m.shape
    sm = SurfaceMeasurement(_intrinsics(w, h), levels=1, device=ctx, **params)
    return sm.measure(depth_m)[0]["depth_m"]


@pytest.mark.parametrize("width,height", [(1, 1), (5, 3), (17, 13), (67, 9), (640, 480)])
def test_matches_reference(ctx, width, height):
    depth = ref.smooth_scene_depth_m(height, width, seed=width * height)
    out = _filtered(ctx, depth)
    expected = ref.bilateral_filter(depth, 4.5, 0.03, 3)
    np.testing.assert_allclose(out, expected, rtol=0, atol=TOL_M)
    np.testing.assert_array_equal(out == 0, depth == 0)  # invalid stays invalid, valid stays valid


@pytest.mark.parametrize("radius_px,sigma_space_px,sigma_depth_m", [(0, 1.0, 0.01), (1, 0.7, 0.1), (6, 3.0, 0.02), (3, 4.5, 2.0)])
def test_parameters(ctx, radius_px, sigma_space_px, sigma_depth_m):
    """sigma_depth_m = 2 m: holes (0 m) would get weights ~0.8 if they were not skipped."""
    depth = ref.smooth_scene_depth_m(23, 31, seed=radius_px, noise_m=0.02, hole_fraction=0.2)
    out = _filtered(ctx, depth, radius_px=radius_px, sigma_space_px=sigma_space_px, sigma_depth_m=sigma_depth_m)
    expected = ref.bilateral_filter(depth, sigma_space_px, sigma_depth_m, radius_px)
    np.testing.assert_allclose(out, expected, rtol=0, atol=TOL_M)
    if radius_px == 0:
        np.testing.assert_array_equal(out, depth)  # a 1x1 window is the identity (w = 1 exactly)


def test_smooths_noise_and_keeps_a_step(ctx):
    rng = np.random.default_rng(1)
    depth = np.where(np.arange(40)[None, :] < 20, 1.0, 2.0) + rng.normal(0.0, 0.005, (30, 40))
    out = _filtered(ctx, depth.astype(np.float32))
    assert np.std(out[5:25, 5:15] - 1.0) < 0.5 * np.std(depth[5:25, 5:15] - 1.0)
    # pixels next to the 1 m step keep their side: weights across it are exp(-1/0.0018) ~ 0
    assert np.all(np.abs(out[:, 19] - 1.0) < 0.02) and np.all(np.abs(out[:, 20] - 2.0) < 0.02)


def test_all_invalid_stays_zero(ctx):
    out = _filtered(ctx, np.zeros((13, 17), np.float32))
    assert out.dtype == np.float32 and not np.any(out)


@pytest.mark.parametrize("width,height,levels,filter_level", [(2, 2, 2, 1), (5, 3, 2, 1), (17, 13, 3, 1),
                                                               (67, 9, 3, 2), (640, 480, 3, 1)])
def test_filter_level_matches_reference(ctx, width, height, levels, filter_level):
    """Filtering at a coarser level: the levels below it are the unfiltered pyramid (level 0 the
    raw depth, exactly), the filter runs with sigma_space_px / 2^level and radius
    ceil(radius_px / 2^level), and the levels above are pyramid steps of its output."""
    depth = ref.smooth_scene_depth_m(height, width, seed=width + height, hole_fraction=0.1)
    sm = SurfaceMeasurement(_intrinsics(width, height), levels=levels, filter_level=filter_level, device=ctx)
    out = sm.measure(depth)
    expected = ref.surface_measurement(depth, _intrinsics(width, height), levels, 4.5, 0.03, 3, filter_level)
    np.testing.assert_array_equal(out[0]["depth_m"], depth)
    for maps, want in zip(out, expected):
        np.testing.assert_allclose(maps["depth_m"], want["depth_m"], rtol=0, atol=TOL_M)
        np.testing.assert_array_equal(maps["depth_m"] == 0, want["depth_m"] == 0)


def test_filter_level_all_invalid_stays_zero(ctx):
    sm = SurfaceMeasurement(_intrinsics(17, 13), levels=3, filter_level=1, device=ctx)
    assert not any(np.any(maps["depth_m"]) for maps in sm.measure(np.zeros((13, 17), np.float32)))


@pytest.mark.parametrize(
    "depth,match",
    [
        (np.ones((3, 4), np.float64), "float32"),
        (np.ones((4, 3), np.float32), "depth_m"),
        (np.ones((3, 4, 1), np.float32), "depth_m"),
        (np.full((3, 4), np.nan, np.float32), "finite"),
        (np.full((3, 4), -1.0, np.float32), ">= 0"),
    ],
)
def test_bad_depth_is_value_error(ctx, depth, match):
    sm = SurfaceMeasurement(_intrinsics(4, 3), levels=1, device=ctx)
    with pytest.raises(ValueError, match=match):
        sm.measure(depth)


@pytest.mark.parametrize(
    "kwargs,match",
    [({"sigma_space_px": 0.0}, "sigma_space_px"), ({"sigma_depth_m": -1.0}, "sigma_depth_m"),
     ({"radius_px": 16}, "radius_px"), ({"radius_px": 1.5}, "radius_px"), ({"filter_level": 1}, "filter_level"),
     ({"filter_level": -1}, "filter_level")],
)
def test_bad_parameters_are_value_errors(ctx, kwargs, match):
    with pytest.raises(ValueError, match=match):
        SurfaceMeasurement(_intrinsics(4, 3), levels=1, device=ctx, **kwargs)
