"""Voxel storage: slab split, packing round trips, limits."""
import numpy as np
import pytest

from vkfusion import _native
from vkfusion.voxel_grid import EMPTY_VOXEL, pack_colors, pack_voxels, to_grid, to_linear, unpack_colors, unpack_voxels


def _desc(resolution, color=False):
    d = _native.GridDesc()
    d.resolution = resolution
    d.voxel_size_m = 0.01
    d.truncation_m = 0.03
    d.max_weight = 64.0
    d.color = color
    return d


def test_pack_round_trip_within_quantisation():
    rng = np.random.default_rng(0)
    t = rng.uniform(-1, 1, 1000).astype(np.float32)
    w = rng.uniform(0, 64, 1000).astype(np.float32)
    t2, w2 = unpack_voxels(pack_voxels(t, w, 64.0), 64.0)
    np.testing.assert_allclose(t2, t, atol=0.5 / 32767 + 1e-7)  # snorm16 half step
    np.testing.assert_allclose(w2, w, atol=0.5 * 64 / 65535 + 1e-6)  # unorm16 half step
    assert unpack_voxels(np.array([EMPTY_VOXEL]), 64.0) == (1.0, 0.0)


def test_grid_order_round_trip():
    grid = np.arange(2 * 3 * 5).reshape(2, 3, 5)
    linear = to_linear(grid)
    assert linear[1] == grid[1, 0, 0] and linear[2] == grid[0, 1, 0] and linear[6] == grid[0, 0, 1]
    np.testing.assert_array_equal(to_grid(linear, (2, 3, 5)), grid)


def test_colors_round_trip():
    rgb = np.random.default_rng(1).integers(0, 256, (7, 3)).astype(np.uint8)
    np.testing.assert_array_equal(unpack_colors(pack_colors(rgb)), rgb)


@pytest.mark.parametrize("resolution", [(1, 1, 1), (3, 5, 7), (64, 64, 64)])
def test_upload_download_and_clear(ctx, resolution):
    grid = _native.VoxelGrid(ctx, _desc(resolution, color=True))
    n = int(np.prod(resolution))
    assert grid.voxel_count == n and grid.slab_count == 1
    np.testing.assert_array_equal(grid.download_tsdf(), np.full(n, EMPTY_VOXEL))
    data = np.random.default_rng(2).integers(0, 2**32, n, dtype=np.uint32)
    grid.upload_tsdf(data)
    grid.upload_color(data[::-1].copy())
    np.testing.assert_array_equal(grid.download_tsdf(), data)
    np.testing.assert_array_equal(grid.download_color(), data[::-1])
    grid.clear()
    np.testing.assert_array_equal(grid.download_tsdf(), np.full(n, EMPTY_VOXEL))


def test_512_cubed_splits_into_four_slabs(ctx):
    grid = _native.VoxelGrid(ctx, _desc((512, 512, 512)))
    assert grid.slab_count == 4
    data = grid.download_tsdf()
    assert data.size == 512**3 and data[0] == EMPTY_VOXEL and data[-1] == EMPTY_VOXEL


def test_limits_are_value_errors(ctx):
    with pytest.raises(ValueError, match="exceeds the maximum"):
        _native.VoxelGrid(ctx, _desc((513, 512, 512)))
    with pytest.raises(ValueError, match="resolution"):
        _native.VoxelGrid(ctx, _desc((0, 4, 4)))
    grid = _native.VoxelGrid(ctx, _desc((2, 2, 2)))
    with pytest.raises(ValueError, match="8 packed voxels"):
        grid.upload_tsdf(np.zeros(7, np.uint32))
    with pytest.raises(ValueError, match="no colour"):
        grid.download_color()


@pytest.mark.parametrize("resolution", [(1, 1, 1), (9, 8, 17), (16, 3, 5)])
def test_brick_flags_follow_upload_and_clear(ctx, resolution):
    from vkfusion.reference.tsdf import brick_occupancy, brick_resolution

    grid = _native.VoxelGrid(ctx, _desc(resolution))
    B = brick_resolution(resolution)
    assert tuple(grid.brick_resolution) == B
    assert not grid.download_brick_flags().any()
    rng = np.random.default_rng(sum(resolution))
    weight = (rng.random(resolution) < 0.02).astype(np.float32)
    grid.upload_tsdf(pack_voxels(to_linear(np.zeros(resolution, np.float32)), to_linear(weight), 1.0))
    flags = grid.download_brick_flags().reshape(B[::-1]).transpose(2, 1, 0)
    np.testing.assert_array_equal(flags != 0, brick_occupancy(weight))  # exact: recomputed from the voxels
    grid.clear()
    assert not grid.download_brick_flags().any()
