"""icp_intensity_convert / icp_intensity_downsample / icp_intensity_band / icp_intensity_gradient (ICP's
photometric term, via vkf::Icp::record_intensity and record_reference) against
vkfusion.reference.icp_intensity."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import _native
from vkfusion.engine import Buffer, CommandStream
from vkfusion.reference.icp_intensity import (icp_intensity_band, icp_intensity_bands, icp_intensity_convert,
                                              icp_intensity_gradient)
from vkfusion.voxel_grid import pack_colors

SIZES = [(1, 1), (2, 1), (1, 7), (7, 5), (33, 17), (161, 121)]
LEVELS = 3
BAND_SHIFT = 4  # FusionConfig's icp_intensity_band_levels
# float32 on both sides; the GPU's unpackUnorm4x8 and dot may round differently from numpy's
# float64 then float32: 2e-6 on intensities in [0, 1], and 4e-6 on their differences
TOL = 2e-6
BAND_TOL = 4e-6  # a band is a difference of two such intensities


def random_rgb(w: int, h: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)


def run_intensity(ctx, rgb: np.ndarray, reference: bool):
    """The live band-passed intensity of rgb and, when asked, the reference maps made from it."""
    h, w = rgb.shape[:2]
    icp = _native.Icp(ctx, w, h, LEVELS, True, True, 0, 0.05, 0.2, BAND_SHIFT)
    colour = Buffer(ctx, w * h * 4, "upload", "test colour")
    colour.upload(pack_colors(rgb))
    stream = CommandStream(ctx)
    stream.begin()
    icp.record_intensity(stream, colour, list(range(LEVELS)))
    if reference:
        stream.barrier()
        icp.record_reference(stream, list(range(LEVELS)))
    stream.submit()
    stream.wait()
    live, refs = [], []
    for l in range(LEVELS):
        lw, lh = icp.level_size(l)
        live.append(np.frombuffer(icp.live_intensity(l).download(lw * lh * 4), np.float32).reshape(lh, lw))
        if reference:
            refs.append(np.frombuffer(icp.reference_intensity(l).download(lw * lh * 16), np.float32).reshape(lh, lw, 4))
    return live, refs, stream


@pytest.mark.parametrize("size", SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
def test_band_passed_intensity_matches_reference(ctx, size):
    w, h = size
    rgb = random_rgb(w, h, seed=w * 100 + h)
    live, _, stream = run_intensity(ctx, rgb, reference=False)
    expected = icp_intensity_bands(icp_intensity_convert(rgb), LEVELS, BAND_SHIFT)
    for l in range(LEVELS):
        assert live[l].shape == expected[l].shape
        np.testing.assert_allclose(live[l], expected[l], rtol=0, atol=BAND_TOL)
    assert stream.stage_ms["icp_intensity"] > 0.0


@pytest.mark.parametrize("size", SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
def test_reference_maps_match_reference(ctx, size):
    w, h = size
    rgb = random_rgb(w, h, seed=w * 100 + h + 1)
    live, refs, _ = run_intensity(ctx, rgb, reference=True)
    for l in range(LEVELS):
        expected = icp_intensity_gradient(live[l])
        np.testing.assert_allclose(refs[l], expected, rtol=0, atol=2 * BAND_TOL)


def test_reference_gradient_of_a_ramp():
    """Exact by hand: a ramp of 0.01 per pixel along u and 0.02 along v, one-sided at the border
    (the same slope), and 0 across a 1-pixel-wide image."""
    u, v = np.meshgrid(np.arange(5), np.arange(4))
    ref = icp_intensity_gradient((0.01 * u + 0.02 * v).astype(np.float32))
    np.testing.assert_allclose(ref[..., 1], 0.01, atol=1e-7)
    np.testing.assert_allclose(ref[..., 2], 0.02, atol=1e-7)
    assert np.all(ref[..., 3] == 1.0)
    flat = icp_intensity_gradient(np.full((1, 3), 0.5, np.float32))
    assert np.all(flat[..., 1:3] == 0.0)


def test_the_band_removes_slow_shading_and_keeps_edges():
    """By hand: the block means of a linear ramp, sampled bilinearly at pixel centres, are the ramp
    itself, so away from the border (no clamping) a ramp's band is 0.5 exactly; a ramp added to
    a step edge leaves the edge's jump but for the low-pass's own rise across one pixel (a
    sixteenth of the step here); a constant image is 0.5 everywhere."""
    u, v = np.meshgrid(np.arange(64, dtype=np.float64), np.arange(48, dtype=np.float64))
    ramp = 0.2 + 0.004 * u + 0.003 * v
    coarse = ramp.reshape(3, 16, 4, 16).mean(axis=(1, 3))
    band = icp_intensity_band(ramp.astype(np.float32), coarse.astype(np.float32), 4)
    np.testing.assert_allclose(band[8:-8, 8:-8], 0.5, atol=1e-6)
    edge = ramp + 0.3 * (u >= 32)
    coarse = edge.reshape(3, 16, 4, 16).mean(axis=(1, 3))
    band = icp_intensity_band(edge.astype(np.float32), coarse.astype(np.float32), 4)
    assert 0.9 * 0.3 < band[24, 32] - band[24, 31] < 0.3
    flat = icp_intensity_band(np.full((5, 7), 0.8, np.float32), np.full((1, 1), 0.8, np.float32), 3)
    np.testing.assert_allclose(flat, 0.5, atol=1e-6)


def test_grey_weights_and_black_and_white():
    rgb = np.array([[[0, 0, 0], [255, 255, 255], [255, 0, 0], [0, 255, 0], [0, 0, 255]]], np.uint8)
    np.testing.assert_allclose(icp_intensity_convert(rgb)[0], [0.0, 1.0, 0.299, 0.587, 0.114], atol=1e-6)
    with pytest.raises(ValueError, match="uint8"):
        icp_intensity_convert(rgb.astype(np.float32))


def test_intensity_needs_the_photometric_term(ctx):
    icp = _native.Icp(ctx, 8, 8, 1, True, True, 0, 0.0, 0.0, 0)
    assert not icp.has_photometric
    stream = CommandStream(ctx)
    stream.begin()
    with pytest.raises(ValueError, match="without the photometric term"):
        icp.record_intensity(stream, Buffer(ctx, 256), [0])
    with pytest.raises(ValueError, match="needs photometric_weight_m > 0"):
        icp.record_model_pyramid(stream, Buffer(ctx, 1024), Buffer(ctx, 1024), 0.05)
        icp.record_reduce(stream, 0, Buffer(ctx, 1024), Buffer(ctx, 1024), np.eye(4), np.eye(4), np.eye(4), [1, 1, 0, 0], 0.1,
                          20.0, True, 1.0)
    stream.submit()
    stream.wait()
    with pytest.raises(ValueError, match="max_intensity_difference"):
        _native.Icp(ctx, 8, 8, 1, True, True, 0, 0.05, 0.0, 1)
    with pytest.raises(ValueError, match="band_shift"):
        _native.Icp(ctx, 8, 8, 2, True, True, 0, 0.05, 0.2, 0)
    small = _native.Icp(ctx, 8, 8, 1, True, True, 0, 0.05, 0.2, 1)
    stream.begin()
    with pytest.raises(ValueError, match="intensity_huber"):
        small.record_model_pyramid(stream, Buffer(ctx, 1024), Buffer(ctx, 1024), 0.05)
        small.record_reduce(stream, 0, Buffer(ctx, 1024), Buffer(ctx, 1024), np.eye(4), np.eye(4), np.eye(4),
                            [1, 1, 0, 0], 0.1, 20.0, True, 0.0)
    with pytest.raises(ValueError, match="colour"):
        small.record_intensity(stream, Buffer(ctx, 255), [0])
    with pytest.raises(ValueError, match="out of range"):
        small.record_intensity(stream, Buffer(ctx, 256), [1])
    stream.submit()
    stream.wait()
