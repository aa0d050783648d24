"""Pool pages of any size (BlockMap::page_blocks, SLAB_SHIFT of tsdf_voxel.glsl): a map whose pages
are a few hundred blocks, so that the walk of test_map_streaming spreads over 3 or 4 pages, fuses,
raycasts, renders, meshes and streams exactly as the one-page map of the device's page size.

The device's page (lavapipe: 65536 blocks, one 128 MiB buffer) holds the whole walk in one page;
the small pages put most blocks on pages 1..3, so every kernel's page selection and every copy
between pages (compaction when blocks leave, downloads, swapped-in blocks) is exercised.
"""
from __future__ import annotations

import numpy as np
import pytest
from test_map_streaming import budget_bytes, fuse, sorted_triangles, unbudgeted, walk

from vkfusion import _native
from vkfusion.checks import map_warnings
from vkfusion.maps import SparseTSDFVolume

SMALL_PAGE = 2048  # the walk's 5054 blocks span 3 pages
BUDGET_PAGE = 512  # the budget's ~1700 blocks span 4 pages


def test_the_device_page_is_the_largest_one_buffer_holds(ctx):
    vol = SparseTSDFVolume(0.02)
    limits = ctx.selected["limits"]
    page_bytes = vol.page_blocks * 512 * 4
    limit = min(limits["max_storage_buffer_range"],
                limits["max_memory_allocation_size"] or limits["max_storage_buffer_range"])
    assert vol.page_blocks & (vol.page_blocks - 1) == 0 and page_bytes <= limit < 2 * page_bytes
    assert vol.block_capacity == 4 * vol.page_blocks
    assert vol.native.map.table_entries >= 2 * vol.block_capacity  # the hash at most half full


@pytest.mark.parametrize("page_blocks", [0, 3, 1000, 2**31])
def test_a_page_that_is_no_power_of_two_or_over_one_buffer_is_refused(page_blocks):
    with pytest.raises(ValueError, match="page_blocks"):
        SparseTSDFVolume(0.02, page_blocks=page_blocks)


def test_small_pages_fuse_raycast_render_and_mesh_as_one_page():
    ref, _ = unbudgeted()
    intrinsics, frames = walk()
    vol = fuse(frames, intrinsics, SparseTSDFVolume(ref.voxel_size_m, color=True, initial_blocks=1024,
                                                    page_blocks=SMALL_PAGE))
    assert ref.native.map.page_count == 1 and vol.native.map.page_count == 3
    keys = ref.block_keys()
    assert set(map(tuple, vol.block_keys())) == set(map(tuple, keys))
    t_ref, c_ref = ref.blocks(keys)
    t, c = vol.blocks(keys)
    assert np.array_equal(t, t_ref) and np.array_equal(c, c_ref)
    for depth, _, T in frames[10::16]:  # views of the blocks on the last pages as well
        for a, b in zip(ref.raycast(intrinsics, T, depth_hint_m=depth), vol.raycast(intrinsics, T, depth_hint_m=depth)):
            assert np.array_equal(a, b, equal_nan=True)
    eye, target = frames[30][2][:3, 3], frames[40][2][:3, 3]
    for mode in ("shaded", "color"):
        assert np.array_equal(ref.render(eye, target, mode=mode, width=96, height=72)[0],
                              vol.render(eye, target, mode=mode, width=96, height=72)[0])
    a, b = ref.extract_mesh(), vol.extract_mesh()
    assert len(a.faces) > 1000
    assert np.array_equal(sorted_triangles(a), sorted_triangles(b))


def test_small_pages_stream_under_a_budget_as_without_one():
    ref, _ = unbudgeted()
    intrinsics, frames = walk()
    budget = budget_bytes()
    peaks: list[int] = []
    vol = fuse(frames, intrinsics, SparseTSDFVolume(ref.voxel_size_m, color=True, initial_blocks=1024,
                                                    device_budget_bytes=budget, page_blocks=BUDGET_PAGE), peaks)
    assert vol.block_capacity > 3 * BUDGET_PAGE and vol.native.map.page_count == 4
    assert max(peaks) <= budget
    s = vol.summary()
    assert s["swap_outs"] > 0 and s["swap_ins"] > 0 and s["dropped_blocks"] == 0 and s["swap_conflicts"] == 0
    keys = ref.all_block_keys()
    observed = np.any(ref.blocks(keys)[0] >> 16, axis=1)
    assert set(map(tuple, vol.all_block_keys())) >= set(map(tuple, keys[observed]))
    t_ref, c_ref = ref.blocks(keys)
    t, c = vol.blocks(keys)
    assert np.array_equal(t, t_ref) and np.array_equal(c, c_ref)
    assert not any("pool pages" in w for w in map_warnings(None, vol))  # the budget bounds it, not the pages


def test_a_budget_beyond_four_pages_streams_at_their_capacity_and_says_so():
    intrinsics, frames = walk()
    budget = budget_bytes()
    vol = fuse(frames, intrinsics, SparseTSDFVolume(0.02, color=True, initial_blocks=1024,
                                                    device_budget_bytes=budget, page_blocks=256))
    s = vol.summary()
    m = vol.native.map
    assert s["block_capacity"] == 1024 < 0.7 * (budget - m.fixed_bytes) // m.slot_bytes
    assert vol.peak_memory_bytes <= s["map_capacity_bytes"] + 2**20  # + deferred lists grown
    assert s["swap_outs"] > 0 and s["dropped_blocks"] == 0
    warning = [w for w in map_warnings(None, vol) if "pool pages" in w]
    assert len(warning) == 1 and "of 256 blocks" in warning[0], map_warnings(None, vol)


def test_the_native_desc_takes_the_page_size(ctx):
    desc = _native.SparseDesc()
    desc.voxel_size_m, desc.truncation_m, desc.max_weight, desc.initial_blocks = 0.02, 0.08, 64.0, 16
    desc.page_blocks = 64
    vol = _native.SparseTsdfVolume(ctx, desc)
    assert vol.map.page_blocks == 64 and vol.map.max_capacity == 256
