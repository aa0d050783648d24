"""vkfusion.maps.host_blocks.HostBlocks and vkfusion.maps.view (blocks_in_view, DepthTiles): pure numpy."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.camera import Intrinsics
from vkfusion.maps.host_blocks import KEY_RANGE, HostBlocks, pack_keys
from vkfusion.maps.mesh_chunks import unpack
from vkfusion.maps.view import DepthTiles, blocks_in_view


def blocks(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    keys = np.unique(rng.integers(-50, 50, (3 * n, 3)).astype(np.int32), axis=0)[:n]
    return keys, rng.integers(0, 2**32, (len(keys), 512), dtype=np.uint32), \
        rng.integers(0, 2**32, (len(keys), 512), dtype=np.uint32)


def test_put_get_take_round_trip_and_rows_are_reused():
    keys, tsdf, color = blocks(3000)
    host = HostBlocks(color=True)
    host.put(keys, tsdf, color)
    assert len(host) == len(keys)
    order = np.random.default_rng(1).permutation(len(keys))
    t, c = host.get(keys[order])
    assert np.array_equal(t, tsdf[order]) and np.array_equal(c, color[order])
    before = host.nbytes
    t, _ = host.take(keys[:1000])
    assert np.array_equal(t, tsdf[:1000]) and len(host) == len(keys) - 1000
    assert not host.contains(keys[:1000]).any() and host.contains(keys[1000:]).all()
    host.put(keys[:1000], tsdf[:1000], color[:1000])  # into the freed rows: no growth
    assert host.nbytes == before and len(host) == len(keys)
    assert np.array_equal(np.sort(pack_keys(host.keys())), np.sort(pack_keys(keys)))


def test_a_held_block_cannot_be_put_twice_nor_a_missing_one_taken():
    keys, tsdf, _ = blocks(10)
    host = HostBlocks(color=False)
    host.put(keys, tsdf, None)
    with pytest.raises(ValueError, match="already held"):
        host.put(keys[:1], tsdf[:1], None)
    with pytest.raises(KeyError):
        host.take(keys[:1] + 1000)
    assert len(host) == 10 and host.get(keys)[1] is None


def test_keys_pack_and_unpack_at_the_range_limits():
    keys = np.array([[KEY_RANGE - 1, -(KEY_RANGE - 1), 0], [-1, 1, -1]], np.int32)
    assert np.array_equal(unpack(pack_keys(keys)), keys)
    with pytest.raises(ValueError, match="beyond"):
        pack_keys(np.array([[KEY_RANGE, 0, 0]]))


INTR = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)


def test_blocks_in_view_follow_the_frustum_depth_and_margin():
    voxel = 0.01  # blocks of 8 cm
    T = np.eye(4)
    centre_block = lambda p: np.floor(np.asarray(p) / 0.08).astype(np.int32)  # noqa: E731
    ahead, behind = centre_block([0, 0, 1.0]), centre_block([0, 0, -1.0])
    far, wide = centre_block([0, 0, 3.0]), centre_block([2.0, 0, 1.0])  # half width at 1 m: 0.64 m
    keys = np.stack([ahead, behind, far, wide])
    assert blocks_in_view(keys, voxel, INTR, T, 2.0, 0.0).tolist() == [True, False, False, False]
    assert blocks_in_view(keys, voxel, INTR, T, 2.0, 1.5).tolist() == [True, True, True, True]
    # the camera turned round sees what was behind it
    turn = np.diag([-1.0, 1.0, -1.0, 1.0])
    assert blocks_in_view(keys, voxel, INTR, turn, 2.0, 0.0).tolist() == [False, True, False, False]
    assert blocks_in_view(np.zeros((0, 3), np.int32), voxel, INTR, T, 2.0, 0.0).shape == (0,)


@pytest.mark.parametrize("shape", [(1, 1), (17, 33), (48, 64), (93, 7)])
def test_depth_tiles_give_the_deepest_valid_depth_over_any_tile_rectangle(shape):
    rng = np.random.default_rng(shape[0])
    depth = rng.uniform(0.3, 5.0, shape).astype(np.float32)
    depth[rng.random(shape) < 0.3] = 0.0
    tiles = DepthTiles(depth, tile_px=4)
    th, tw = tiles.shape
    assert (th, tw) == (-(-shape[0] // 4), -(-shape[1] // 4))
    grid = np.zeros((th * 4, tw * 4), np.float32)
    grid[:shape[0], :shape[1]] = depth
    per_tile = grid.reshape(th, 4, tw, 4).max(axis=(1, 3))
    y0, x0 = rng.integers(0, th, 200), rng.integers(0, tw, 200)
    y1, x1 = np.minimum(y0 + rng.integers(0, th, 200), th - 1), np.minimum(x0 + rng.integers(0, tw, 200), tw - 1)
    got = tiles.max_over(y0, y1, x0, x1)
    for i in range(200):  # each rectangle grown by one tile, against the tiles' own maxima
        want = per_tile[max(y0[i] - 1, 0):y1[i] + 2, max(x0[i] - 1, 0):x1[i] + 2].max()
        assert got[i] == want


def test_depth_tiles_of_an_all_invalid_image_hold_zero():
    tiles = DepthTiles(np.zeros((5, 40), np.float32))
    assert tiles.max_over(np.array([0]), np.array([0]), np.array([0]), np.array([2])).tolist() == [0.0]
    with pytest.raises(ValueError, match="non-empty"):
        DepthTiles(np.zeros((0, 4), np.float32))


def test_blocks_behind_the_measured_wall_are_hidden_but_not_those_behind_its_doorway():
    voxel, margin = 0.01, 0.04
    depth = np.full((INTR.height, INTR.width), 1.0, np.float32)  # a wall 1 m ahead
    depth[:, 40:] = 4.0  # a doorway on the right shows a wall 4 m away
    tiles = DepthTiles(depth, tile_px=8)
    at = lambda x, z: np.floor(np.array([x, 0.0, z]) / 0.08).astype(np.int32)  # noqa: E731
    left, right = -0.3, 0.5  # camera x at 1 m seen left and right of the doorway edge (u = 40 at x 0.17 z)
    keys = np.stack([at(left, 0.5), at(left, 1.0), at(left, 2.5), at(right * 2.5, 2.5), at(right * 4, 4.0)])
    frustum = blocks_in_view(keys, voxel, INTR, np.eye(4), 5.0, margin)
    assert frustum.all()
    assert blocks_in_view(keys, voxel, INTR, np.eye(4), 5.0, margin, tiles).tolist() == [True, True, False, True, True]
    holes = DepthTiles(np.where(depth > 2.0, 0.0, depth).astype(np.float32), tile_px=8)  # nothing measured there
    assert blocks_in_view(keys, voxel, INTR, np.eye(4), 5.0, margin, holes).tolist() == [True, True, False, False, False]


@pytest.mark.parametrize("seed", range(3))
def test_no_block_the_truncation_band_reaches_is_hidden(seed):
    """Every block holding a point within `margin` of a valid pixel's ray between depth -
    margin and depth + margin stays in view, whatever the depth image (rough, holed, mirrored)."""
    rng = np.random.default_rng(seed)
    intr = INTR if seed != 2 else Intrinsics(64, 48, 50.0, -50.0, 31.5, 23.5)
    depth = rng.uniform(0.4, 3.0, (intr.height, intr.width)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.4] = 0.0
    angle = rng.uniform(-0.5, 0.5)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]]
    T[:3, 3] = rng.uniform(-1, 1, 3)
    voxel, margin = 0.01, 0.04
    v, u = np.nonzero(depth)
    d = depth[v, u]
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(d)], axis=1)
    s = rng.uniform(-margin, margin, (len(d), 1))
    lateral = rng.uniform(-margin, margin, (len(d), 3)) / np.sqrt(3.0)
    cam = rays * (d[:, None] + s) + lateral
    world = cam @ T[:3, :3].T + T[:3, 3]
    reached = np.unique(np.floor(world / (8 * voxel)).astype(np.int32), axis=0)
    tiles = DepthTiles(depth, tile_px=8)
    assert blocks_in_view(reached, voxel, intr, T, 3.0 + margin, margin, tiles).all()
