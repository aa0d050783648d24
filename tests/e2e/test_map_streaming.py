"""Building-scale maps (vkfusion.maps.streaming, mesh_chunks): a walk whose map is several times
the device budget fuses bit for bit as without one, its mesh streams into a welded PLY equal to the
whole map's, and save -> load -> go on gives the map of an uninterrupted run.

The walk: 48 frames (80 x 60) along the synthetic 12 m corridor and 12 back to the start, fused
with the true poses on 2 cm voxels. The budget holds a third of the blocks the walk observes (and
at least twice the most one frame reaches), so blocks must leave and come back.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
import trimesh

from vkfusion.maps import SparseTSDFVolume
from vkfusion.synthetic.scene import corridor_scene
from vkfusion.synthetic.sequence import SyntheticSequence
from vkfusion.synthetic.trajectory import corridor_walk

VOXEL_M = 0.02
FORWARD = 48
DEPTH_MAX_M = 3.0


@lru_cache(maxsize=1)
def walk():
    poses = corridor_walk(FORWARD, seed=3, step_m=0.2)
    seq = SyntheticSequence(FORWARD, 80, 60, seed=3, trajectory=poses, scene=corridor_scene())
    frames = []
    for i in range(FORWARD):
        depth, color, T, _ = seq.frame(i)  # depth to a sensor's range, as FusionConfig.depth_max_m
        frames.append((np.where(depth <= DEPTH_MAX_M, depth, np.float32(0.0)), color, T))
    return seq.intrinsics, frames + frames[::-4]  # and back to the start


def fuse(frames, intrinsics, volume, peaks=None):
    for depth, color, T in frames:
        volume.integrate(depth, intrinsics, T, color=color)
        if peaks is not None:
            peaks.append(volume.memory_bytes)
    return volume


@lru_cache(maxsize=1)
def unbudgeted():
    intrinsics, frames = walk()
    most = 0
    vol = SparseTSDFVolume(VOXEL_M, color=True, initial_blocks=1024)
    for f in frames:
        before = vol.allocated_blocks
        fuse([f], intrinsics, vol)
        most = max(most, vol.allocated_blocks - before, vol.native.last_stats.visible - vol.native.last_stats.view_listed)
    return vol, most


def budget_bytes() -> int:
    vol, most = unbudgeted()
    m = vol.native.map
    blocks = max(vol.allocated_blocks // 3, 2 * most, 1024)
    return int(m.fixed_bytes + blocks * m.slot_bytes)


def fuse_under_budget(voxel_m: float, budget: int):
    """(volume, device bytes after each frame): the walk fused under `budget` bytes."""
    intrinsics, frames = walk()
    peaks: list[int] = []
    vol = fuse(frames, intrinsics, SparseTSDFVolume(voxel_m, color=True, initial_blocks=1024,
                                                    device_budget_bytes=budget), peaks)
    return vol, peaks


@lru_cache(maxsize=1)
def budgeted():
    return fuse_under_budget(VOXEL_M, budget_bytes())


def test_the_walk_needs_several_budgets():
    vol, _ = unbudgeted()
    assert vol.allocated_blocks * vol.native.map.slot_bytes > 2.5 * (budget_bytes() - vol.native.map.fixed_bytes)


def test_a_map_bigger_than_its_budget_fuses_exactly_as_without_one():
    ref, _ = unbudgeted()
    vol, peaks = budgeted()
    assert max(peaks) <= budget_bytes() and vol.peak_memory_bytes <= budget_bytes()
    s = vol.summary()
    assert s["swap_outs"] > 0 and s["swap_ins"] > 0 and vol.host_blocks > 0 and vol.host_memory_bytes > 0
    assert s["dropped_blocks"] == 0 and s["swap_conflicts"] == 0 and s["budget_overflow_views"] == 0
    keys = ref.all_block_keys()
    mine = vol.all_block_keys()
    assert len(np.unique(mine, axis=0)) == len(mine)  # no block twice (device and host)
    observed = np.any(ref.blocks(keys)[0] >> 16, axis=1)
    assert set(map(tuple, mine)) >= set(map(tuple, keys[observed]))
    t_ref, c_ref = ref.blocks(keys)
    t, c = vol.blocks(keys)
    assert np.array_equal(t, t_ref) and np.array_equal(c, c_ref)


def sorted_triangles(mesh) -> np.ndarray:
    tri = np.sort(np.asarray(mesh.vertices, np.float32)[mesh.faces].reshape(-1, 9).view("V36").ravel())
    return tri


def test_export_mesh_streams_a_welded_ply_equal_to_the_whole_extraction(tmp_path):
    ref, _ = unbudgeted()
    whole = ref.extract_mesh()  # one extraction over the device map
    assert len(np.unique(np.floor_divide(ref.all_block_keys(), 16), axis=0)) >= 4  # several chunks
    counts = ref.export_mesh(tmp_path / "mesh.ply")
    ply = trimesh.load(tmp_path / "mesh.ply", process=False)
    assert counts == (len(whole.vertices), len(whole.faces)) == (len(ply.vertices), len(ply.faces))
    # welded as the whole map's extraction: the same positions, each once (but where two voxel edges
    # meet at a voxel centre whose TSDF is exactly 0)
    assert len(np.unique(np.asarray(ply.vertices), axis=0)) == len(np.unique(np.asarray(whole.vertices), axis=0))
    assert np.array_equal(sorted_triangles(ply), sorted_triangles(whole))
    colors = lambda m: np.sort(np.asarray(m.visual.vertex_colors)[:, :3].view("V3").ravel())  # noqa: E731
    assert np.array_equal(colors(ply), colors(whole))
    vol, _ = budgeted()  # device and host blocks
    vol.export_mesh(tmp_path / "budgeted.ply")
    assert np.array_equal(sorted_triangles(trimesh.load(tmp_path / "budgeted.ply", process=False)),
                          sorted_triangles(whole))


def test_save_load_and_go_on_gives_the_uninterrupted_map(tmp_path):
    intrinsics, frames = walk()
    ref, _ = unbudgeted()
    half = len(frames) // 2
    first = fuse(frames[:half], intrinsics, SparseTSDFVolume(VOXEL_M, color=True, initial_blocks=1024,
                                                             device_budget_bytes=budget_bytes()))
    assert first.host_blocks > 0  # the file holds device and host blocks
    first.save(tmp_path / "half.npz")
    second = fuse(frames[half:], intrinsics, SparseTSDFVolume.load(tmp_path / "half.npz"))
    assert second.device_budget_bytes == budget_bytes()
    keys = ref.all_block_keys()
    assert np.array_equal(second.blocks(keys)[0], ref.blocks(keys)[0])
    assert np.array_equal(second.blocks(keys)[1], ref.blocks(keys)[1])


def test_a_budget_too_small_for_1024_blocks_is_refused():
    with pytest.raises(ValueError, match="1024 blocks"):
        SparseTSDFVolume(VOXEL_M, device_budget_bytes=8 * 2**20)


def test_when_host_memory_runs_out_the_map_says_so_and_goes_on(monkeypatch):
    from vkfusion.maps.host_blocks import HostBlocks

    def no_memory(self, keys, tsdf, color):
        raise MemoryError("host memory capped")

    monkeypatch.setattr(HostBlocks, "put", no_memory)
    intrinsics, frames = walk()
    vol = fuse(frames, intrinsics, SparseTSDFVolume(VOXEL_M, color=True, initial_blocks=1024,
                                                    device_budget_bytes=budget_bytes()))
    s = vol.summary()
    assert s["host_memory_full"] > 0 and s["swap_outs"] == 0 and s["dropped_blocks"] > 0 and vol.map_full
    assert vol.peak_memory_bytes <= budget_bytes()
