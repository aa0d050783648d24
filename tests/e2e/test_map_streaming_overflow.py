"""Building-scale maps when one view reaches more blocks than the device budget holds
(vkfusion.maps.streaming: the overflow path, issue #22's house at 5.86 mm).

The corridor walk of test_map_streaming on 1 cm voxels reaches up to about 5300 stored blocks
from one pose (the frustum to 3 m, less what is hidden behind the measured surface), while one
frame's integration requests at most about 2700. A budget of 1.5 times the latter cannot hold the
reach: nothing may come back ahead of such frames, the blocks the integration asks for come back
folded into the blocks it allocates (absorb). The stored blocks the frame's free space reaches
(forgetting, shaders/include/view_front.glsl) are carved only while they are on the device, so
the map equals the unbudgeted one up to the rounding of the fold where both saw the same
observations (the same weight), and otherwise only differs in the free space that host-held
blocks missed: every block that holds a surface is kept, and the TSDF sign differs in few voxels.
Through KinectFusion the fold happens between integration and the tracking raycast, and tracking
must follow the unbudgeted run.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from test_map_streaming import DEPTH_MAX_M, fuse, fuse_under_budget, walk

from vkfusion import FusionConfig, KinectFusion
from vkfusion.loaders import SyntheticLoader
from vkfusion.maps import SparseTSDFVolume
from vkfusion.maps.streaming import VIEW_MARGIN_TRUNCATIONS
from vkfusion.maps.view import DepthTiles, blocks_in_view
from vkfusion.voxel_grid import unpack_voxels

pytestmark = pytest.mark.e2e

VOXEL_M = 0.01
# Tolerances of the fold (merge_blocks): per voxel the TSDF may differ from integrating into the
# stored block by the 16-bit rounding of the frame's observation (<= 1/2 step, divided by the summed
# weight) plus the rounding of the result, a few steps of 1/32767 after many frames; the weight by
# its 16-bit rounding; colour channels by the 8-bit rounding of each fold. A band observation within
# 1/65534 of a truncation of +1 is stored as +1 and then reads as free space, which the free-space
# gate may keep out of a stored voxel below 0.5 where integration would have averaged it in (and
# the voxel's later updates then differ too). Such voxels, and those whose free-space observations
# were missed in host memory, differ in weight (11.7 % of the observed voxels of surface blocks),
# and in TSDF sign in SIGN_SHARE of them at most (0.13 % measured).
TSDF_TOL = 4.0 / 32767.0
WEIGHT_TOL = 1e-3
COLOR_TOL = 3
SIGN_SHARE = 0.005


@lru_cache(maxsize=1)
def unbudgeted():
    intrinsics, frames = walk()
    vol = SparseTSDFVolume(VOXEL_M, color=True, initial_blocks=1024)
    requested = 0
    for f in frames:
        fuse([f], intrinsics, vol)
        requested = max(requested, vol.native.last_stats.visible - vol.native.last_stats.view_listed)
    return vol, requested


def budget_bytes() -> int:
    vol, requested = unbudgeted()
    m = vol.native.map
    return int(m.fixed_bytes + max(3 * requested // 2, 1024) * m.slot_bytes)


@lru_cache(maxsize=1)
def budgeted():
    return fuse_under_budget(VOXEL_M, budget_bytes())


def test_some_views_reach_more_than_the_budget_holds():
    vol, _ = unbudgeted()
    intrinsics, frames = walk()
    keys = vol.all_block_keys()
    margin = VIEW_MARGIN_TRUNCATIONS * vol.truncation_m + 2 * VOXEL_M
    reach = max(int(blocks_in_view(keys, VOXEL_M, intrinsics, T, DEPTH_MAX_M, margin, DepthTiles(d)).sum())
                for d, _, T in frames)
    capacity = (budget_bytes() - vol.native.map.fixed_bytes) // vol.native.map.slot_bytes
    assert reach > 1.2 * capacity


def test_a_view_bigger_than_the_budget_fuses_as_without_one_but_for_free_space():
    ref, _ = unbudgeted()
    vol, peaks = budgeted()
    s = vol.summary()
    assert max(peaks) <= budget_bytes() and vol.peak_memory_bytes <= budget_bytes()
    assert s["budget_overflow_views"] > 0 and s["swap_ins"] > 0 and s["swap_outs"] > 0
    assert s["dropped_blocks"] == 0 and s["swap_conflicts"] == 0
    keys = ref.all_block_keys()
    t_ref, c_ref = ref.blocks(keys)
    tsdf_ref, w_ref = unpack_voxels(t_ref, ref.max_weight)
    surface = np.any((w_ref > 0) & (tsdf_ref < 1.0), axis=1)  # blocks holding more than free space
    mine = vol.all_block_keys()
    assert len(np.unique(mine, axis=0)) == len(mine)
    assert set(map(tuple, mine)) >= set(map(tuple, keys[surface]))
    t, c = vol.blocks(keys[surface])
    tsdf_ref, w_ref, c_ref = tsdf_ref[surface], w_ref[surface], c_ref[surface]
    tsdf, w = unpack_voxels(t, vol.max_weight)
    seen = w_ref > 0
    assert (seen & (np.sign(tsdf) != np.sign(tsdf_ref))).sum() <= SIGN_SHARE * seen.sum()
    same = seen & (np.abs(w - w_ref) <= WEIGHT_TOL)
    assert same.sum() > 0.8 * seen.sum()
    assert np.abs(tsdf - tsdf_ref)[same].max() <= TSDF_TOL
    rgb = lambda packed: packed.view(np.uint8).reshape(*packed.shape, 4)[..., :3].astype(int)  # noqa: E731
    assert np.abs(rgb(c) - rgb(c_ref))[same].max() <= COLOR_TOL


def _track(config):
    loader = SyntheticLoader(n_frames=60, width=160, height=120, seed=4)
    fusion = KinectFusion(loader.intrinsics, config)
    results = [fusion.process(frame) for frame in loader]
    return fusion, np.asarray([r.T_world_cam for r in results]), results


def test_tracking_with_an_overflowing_budget_follows_the_unbudgeted_run():
    config = FusionConfig(voxel_size_m=0.005)
    ref, T_ref, _ = _track(config)
    requested = ref.volume.native.last_stats.visible - ref.volume.native.last_stats.view_listed
    m = ref.volume.native.map
    budget_mb = (m.fixed_bytes + max(3 * requested // 2, 1024) * m.slot_bytes) / 2**20
    fusion, T, results = _track(config.with_(map_budget_mb=budget_mb))
    s = fusion.volume.summary()
    assert all(r.tracked for r in results)
    assert s["swap_ins"] > 0 and s["budget_overflow_views"] > 0 and s["dropped_blocks"] == 0
    assert s["map_device_bytes_peak"] <= budget_mb * 2**20
    assert np.abs(T[:, :3, 3] - T_ref[:, :3, 3]).max() < 1e-3
