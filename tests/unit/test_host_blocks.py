"""vkfusion.maps.host_blocks.HostBlocks and vkfusion.maps.view.blocks_in_view (pure numpy)."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.camera import Intrinsics
from vkfusion.maps.host_blocks import KEY_RANGE, HostBlocks, pack_keys
from vkfusion.maps.mesh_chunks import unpack
from vkfusion.maps.view import blocks_in_view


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
