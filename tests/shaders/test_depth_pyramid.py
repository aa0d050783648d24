"""shaders/depth_pyramid.comp: each GPU level against the reference step applied to the GPU's
previous level (so the bilateral filter's float differences do not enter), plus hand cases."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import Intrinsics, SurfaceMeasurement
from vkfusion.reference import surface_measurement as ref

SIGMA_DEPTH_M = 0.03
MAX_DIFF_M = float(np.float32(3.0) * np.float32(SIGMA_DEPTH_M))  # what the C++ passes (float32)


def _intrinsics(width: int, height: int) -> Intrinsics:
    return Intrinsics(width, height, 525.0, 525.0, (width - 1) / 2, (height - 1) / 2)


def _levels(ctx, depth_m: np.ndarray, levels: int, radius_px: int = 3) -> list[np.ndarray]:
    h, w = depth_m.shape
    sm = SurfaceMeasurement(_intrinsics(w, h), levels=levels, radius_px=radius_px, device=ctx)
    return [level["depth_m"] for level in sm.measure(depth_m)]


@pytest.mark.parametrize("width,height,levels", [(1, 1, 1), (5, 3, 2), (17, 13, 3), (9, 31, 4), (640, 480, 3)])
def test_matches_reference(ctx, width, height, levels):
    depth = ref.smooth_scene_depth_m(height, width, seed=width + height, hole_fraction=0.2)
    out = _levels(ctx, depth, levels)
    for fine, coarse in zip(out, out[1:]):
        assert coarse.shape == (fine.shape[0] // 2, fine.shape[1] // 2)
        # same float32 sum order and one division: 1e-6 m covers a possibly inexact divide
        np.testing.assert_allclose(coarse, ref.pyramid_down(fine, MAX_DIFF_M), rtol=0, atol=1e-6)


def test_block_rule_by_hand(ctx):
    depth = np.array(
        [
            [1.0, 1.02, 0.0, 0.0, 0.0, 3.0, 2.0, 1.05],
            [1.04, 2.0, 0.0, 0.0, 1.0, 1.05, 0.0, 1.1],
        ],
        np.float32,
    )
    coarse = _levels(ctx, depth, levels=2, radius_px=0)[1]  # radius 0: level 0 is the input
    # block 0: reference 1.0 (the nearest), 2.0 is an edge (> 0.09 m away): mean of 1.0, 1.02, 1.04;
    # block 1: no valid pixel; block 2: the nearest (1.0) is the reference though 3.0 comes first,
    # 3.0 rejected; block 3: reference 1.05 in the top-right pixel, 1.1 kept, 2.0 rejected
    f = np.float32
    expected = np.array([[(f(1.0) + f(1.02) + f(1.04)) / f(3), 0.0, (f(1.0) + f(1.05)) / f(2),
                          (f(1.05) + f(1.1)) / f(2)]])
    np.testing.assert_allclose(coarse, expected, rtol=0, atol=1e-7)  # 1e-7 m: one float32 rounding


def test_an_edge_moves_alike_from_either_side(ctx):
    """The coarse image of a mirrored depth image is the mirror of the coarse image, edges
    included (the paper's rule, the block's first pixel as the reference, moved every edge the
    same way), and a block across the edge takes its near side."""
    depth = ref.smooth_scene_depth_m(48, 64, seed=3, hole_fraction=0.1)
    depth[:, 21:] += np.where(depth[:, 21:] > 0.0, 0.5, 0.0)  # an edge inside the blocks of columns 20, 21
    coarse = _levels(ctx, depth, levels=2, radius_px=0)[1]
    mirrored = _levels(ctx, np.ascontiguousarray(depth[:, ::-1]), levels=2, radius_px=0)[1]
    np.testing.assert_array_equal(coarse == 0.0, mirrored[:, ::-1] == 0.0)
    np.testing.assert_allclose(coarse, mirrored[:, ::-1], rtol=0, atol=1e-6)  # 1e-6 m: the sum's order
    blocks = depth[:, 20:22].reshape(24, 2, 2)  # (block row, pixel row, column 20 / 21)
    straddling = np.all(blocks > 0.0, axis=(1, 2))
    assert straddling.sum() >= 10
    near_side = blocks[straddling][:, :, 0].mean(axis=1)  # column 20's two pixels
    np.testing.assert_allclose(coarse[straddling, 10], near_side, rtol=0, atol=1e-6)


def test_all_invalid_and_single_valid(ctx):
    assert not any(np.any(level) for level in _levels(ctx, np.zeros((12, 8), np.float32), levels=3))
    depth = np.zeros((8, 8), np.float32)
    depth[5, 2] = 1.5
    out = _levels(ctx, depth, levels=4, radius_px=0)
    assert [level[5 >> i, 2 >> i] for i, level in enumerate(out[:3])] == [1.5, 1.5, 1.5]
    assert np.count_nonzero(out[1]) == 1 and np.count_nonzero(out[2]) == 1 and out[3][0, 0] == 1.5


@pytest.mark.parametrize("width,height,levels", [(1, 1, 2), (5, 3, 3), (640, 480, 11), (4, 4, 0)])
def test_too_many_levels_is_value_error(ctx, width, height, levels):
    with pytest.raises(ValueError, match="levels"):
        SurfaceMeasurement(_intrinsics(width, height), levels=levels, device=ctx)


def test_level_sizes_floor(ctx):
    sm = SurfaceMeasurement(_intrinsics(17, 13), levels=3, device=ctx)
    assert [tuple(sm.native.level_size(level)) for level in range(3)] == [(17, 13), (8, 6), (4, 3)]
    with pytest.raises(ValueError, match="level 3 out of range"):
        sm.native.depth(3)
