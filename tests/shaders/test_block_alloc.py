"""Sparse block allocation (shaders/block_request.comp, block_retry.comp, block_publish.comp,
block_neighbors.comp, block_insert.comp) against the numpy reference: the blocks each depth frame's
truncation band reaches are allocated exactly once, the hash finds them, the neighbourhood is
exact, the pool grows, and a full map (pool or deferred list) is reported."""
import numpy as np
import pytest

from vkfusion import Intrinsics, SparseTSDFVolume
from vkfusion.reference import sparse_tsdf as ref

VOXEL = 0.01


def _keys(vol) -> set:
    return {tuple(int(v) for v in k) for k in vol.block_keys()}


def _frame(width, height, seed, T=None):
    rng = np.random.default_rng(seed)
    focal = 0.8 * max(width, height) if max(width, height) > 1 else 1.0
    intr = Intrinsics(width, height, focal, focal * 1.05, (width - 1) / 2 + 0.3, (height - 1) / 2 - 0.2)
    depth = rng.uniform(0.4, 2.5, (height, width)).astype(np.float32)
    if width * height > 1:
        depth[rng.random((height, width)) < 0.1] = 0.0  # some invalid pixels
    return intr, depth, (np.eye(4) if T is None else T)


def _check_allocation(vol, visible_union):
    keys = vol.block_keys()
    assert len(keys) == len(_keys(vol)), "a block was allocated twice"
    sure = {tuple(b) for b in visible_union.sure}
    maybe = {tuple(b) for b in visible_union.maybe}
    got = _keys(vol)
    assert sure <= got and got <= maybe, (len(sure - got), len(got - maybe))
    table = np.asarray(vol.native.map.download_table())
    for s, k in enumerate(keys):
        assert ref.find_slot(table, keys, k) == s  # the hash finds every block at its slot
    np.testing.assert_array_equal(np.asarray(vol.native.map.download_neighbors()), ref.neighbors(keys))


class Union:
    def __init__(self):
        self.sure, self.maybe = set(), set()

    def add(self, marked):
        self.sure |= {tuple(b) for b in marked.sure}
        self.maybe |= {tuple(b) for b in marked.maybe}


@pytest.mark.parametrize("size", [(1, 1), (5, 3), (17, 13), (64, 48)])
def test_allocation_matches_reference_over_frames(ctx, size):
    vol = SparseTSDFVolume(VOXEL)
    union = Union()
    for frame in range(3):
        T = np.eye(4)
        T[:3, 3] = (0.05 * frame, -0.03 * frame, 0.02 * frame)
        intr, depth, T = _frame(*size, seed=frame + size[0], T=T)
        before = _keys(vol)
        vol.integrate(depth, intr, T)
        marked = ref.visible_blocks(depth, intr, T, VOXEL, vol.truncation_m)
        union.add(marked)
        stats = vol.native.last_stats
        assert stats.pool_full == 0 and stats.claims_full == 0 and stats.deferred_full == 0 and stats.deferred_left == 0
        listed = ref.listed_blocks(before, depth, intr, T, VOXEL, vol.truncation_m)
        # each visible block listed once, and the stored ones in front of the surface with them
        assert len(listed.sure) <= stats.visible <= len(listed.maybe), (stats.visible, len(listed.sure))
        assert stats.view_listed <= len(before) and stats.visible - stats.view_listed <= len(marked.maybe)
        _check_allocation(vol, union)
    assert vol.allocated_blocks == len(_keys(vol)) > 0


def test_all_invalid_depth_allocates_nothing(ctx):
    vol = SparseTSDFVolume(VOXEL)
    intr, depth, T = _frame(17, 13, seed=1)
    vol.integrate(np.zeros_like(depth), intr, T)
    assert vol.allocated_blocks == 0 and vol.bounds_m() is None
    assert len(vol.extract_mesh().vertices) == 0


def test_pool_grows_from_a_tiny_start_to_the_same_map(ctx):
    intr, depth, T = _frame(64, 48, seed=7)
    big = SparseTSDFVolume(VOXEL)
    small = SparseTSDFVolume(VOXEL, initial_blocks=16)
    for vol in (big, small):
        vol.integrate(depth, intr, T)
    assert small.native.map.capacity > 16 and _keys(small) == _keys(big)
    region = (-1.5, -1.2, 0.2), (300, 240, 260)
    np.testing.assert_array_equal(small.tsdf_region(*region), big.tsdf_region(*region))
    np.testing.assert_array_equal(small.weight_region(*region), big.weight_region(*region))
    assert small.memory_bytes > SparseTSDFVolume(VOXEL, initial_blocks=16).memory_bytes


def test_a_full_map_is_reported_and_keeps_what_fits(ctx):
    intr, depth, T = _frame(64, 48, seed=9)
    needed = len(ref.visible_blocks(depth, intr, T, VOXEL, 0.04).sure)
    vol = SparseTSDFVolume(VOXEL, block_capacity=needed // 2)
    vol.integrate(depth, intr, T)  # completes although not every block fits
    assert vol.allocated_blocks == needed // 2 and vol.map_full and vol.dropped_blocks >= needed - needed // 2
    summary = vol.summary()
    assert summary["map_full"] and summary["dropped_blocks"] == vol.dropped_blocks
    assert (vol.weight_region((-1.5, -1.2, 0.2), (300, 240, 260)) > 0).any()  # what fits was fused


def test_requests_a_full_deferred_list_drops_are_counted(ctx):
    """Requests that meet a claim in progress are put off to the next round in a deferred list;
    when that list is full and cannot grow (max_deferred_requests=1) the requests beyond it are
    dropped on the GPU (STAT_DEFERRED_FULL). Their blocks stay unfused, so they count in
    dropped_blocks and map_full like blocks the pool refused; what was allocated is still exact."""
    intr, depth, T = _frame(64, 48, seed=9)
    marked = ref.visible_blocks(depth, intr, T, VOXEL, 0.04)
    roomy = SparseTSDFVolume(VOXEL)
    roomy.integrate(depth, intr, T)
    assert roomy.native.last_stats.deferred_full == 0 and roomy.dropped_blocks == 0 and not roomy.map_full
    vol = SparseTSDFVolume(VOXEL, max_deferred_requests=1)
    vol.integrate(depth, intr, T)  # completes: the list cannot grow, so nothing would repeat the requests
    stats = vol.native.last_stats
    assert stats.deferred_full > 0 and stats.pool_full == 0 and stats.claims_full == 0  # only the list overflowed
    assert vol.dropped_blocks == stats.deferred_full and vol.map_full
    assert vol.summary()["dropped_blocks"] == vol.dropped_blocks
    got = _keys(vol)
    assert len(got) == vol.allocated_blocks < roomy.allocated_blocks  # some requested blocks were lost
    assert got <= {tuple(b) for b in marked.maybe}
    table, keys = np.asarray(vol.native.map.download_table()), vol.block_keys()
    assert all(ref.find_slot(table, keys, k) == s for s, k in enumerate(keys))


def test_far_from_the_first_camera_at_2mm(ctx):
    """+-100 m from the origin at 2 mm voxels: block coordinates beyond +-6000."""
    vol = SparseTSDFVolume(0.002)
    for x in (-100.0, 100.0):
        T = np.eye(4)
        T[:3, 3] = (x, -3.0, 100.0)
        intr, _, T = _frame(17, 13, seed=3, T=T)
        depth = np.full((13, 17), 1.5, np.float32)  # a plane 1.5 m ahead
        vol.integrate(depth, intr, T)
        marked = ref.visible_blocks(depth, intr, T, 0.002, vol.truncation_m)
        got = _keys(vol)
        assert {tuple(b) for b in marked.sure} <= got
    keys = vol.block_keys()
    assert keys[:, 0].min() < -6000 and keys[:, 0].max() > 6000 and keys[:, 2].min() > 6000
    _, _, d = vol.raycast(intr, T, depth_hint_m=depth, hint_window_m=0.05)
    assert (d[2:-2, 2:-2] > 0).all() and np.abs(d[d > 0] - 1.5).max() < 0.002  # predicted 100 m away


def test_reupload_rebuilds_hash_and_neighbours(ctx, tmp_path):
    intr, depth, T = _frame(40, 30, seed=5)
    vol = SparseTSDFVolume(VOXEL)
    vol.integrate(depth, intr, T)
    vol.save(tmp_path / "map.npz")
    loaded = SparseTSDFVolume.load(tmp_path / "map.npz")
    assert _keys(loaded) == _keys(vol)
    keys = loaded.block_keys()
    table = np.asarray(loaded.native.map.download_table())
    assert all(ref.find_slot(table, keys, k) == s for s, k in enumerate(keys))
    np.testing.assert_array_equal(np.asarray(loaded.native.map.download_neighbors()), ref.neighbors(keys))


def _check_index(vol):
    keys = vol.block_keys()
    table = np.asarray(vol.native.map.download_table())
    assert all(ref.find_slot(table, keys, k) == s for s, k in enumerate(keys))
    np.testing.assert_array_equal(np.asarray(vol.native.map.download_neighbors()), ref.neighbors(keys))


@pytest.mark.parametrize("remove", ["one", "odd", "all", "none"])
def test_removing_and_inserting_blocks_keeps_hash_neighbours_and_voxels(ctx, remove):
    """remove_blocks (compaction + block_insert from slot 0 + block_neighbors) and insert_blocks
    (block_insert from the first new slot): the hash and the neighbourhood are the reference's, and
    the blocks' voxels come back bit for bit."""
    intr, depth, T = _frame(40, 30, seed=7)
    vol = SparseTSDFVolume(VOXEL, color=True)
    vol.integrate(depth, intr, T, color=np.full((30, 40, 3), 90, np.uint8))
    n = vol.allocated_blocks
    slots = {"one": [n // 2], "odd": list(range(1, n, 3)), "all": list(range(n)), "none": []}[remove]
    slots = np.array(slots, np.uint32)
    keys_all = vol.block_keys()
    tsdf_all, color_all = vol.blocks(keys_all)
    keys, tsdf, color, _ = vol.native.download_blocks(slots)
    np.testing.assert_array_equal(keys, keys_all[slots])
    vol.native.remove_blocks(slots)
    assert vol.allocated_blocks == n - len(slots)
    _check_index(vol)
    assert vol.native.insert_blocks(keys, tsdf, color)
    assert vol.allocated_blocks == n
    _check_index(vol)
    t, c = vol.blocks(keys_all)
    np.testing.assert_array_equal(t, tsdf_all)
    np.testing.assert_array_equal(c, color_all)
