"""BlockStreamer: moves the sparse map's blocks between device and host memory between frames.

Before each frame (SparseTSDFVolume.prepare_view) the blocks the view can reach
(vkfusion.maps.view.blocks_in_view: the frustum to the depth limit, grown by VIEW_MARGIN: the
world boxes block_request.comp bounds the truncation band's pieces by reach up to about
2 sqrt(3) truncations beyond it) that wait in host memory come back to the device, where integration and the tracking raycast
find them exactly as they left (bit for bit: the voxels are copied, the hash and neighbourhood
rebuilt). When the pool, with those and the headroom a frame needs (the most blocks one frame has
allocated, twice), would pass HIGH_WATER of the most blocks the device budget allows, the blocks out
of view that were seen least recently move to host memory until the pool is down to LOW_WATER.
Blocks that hold no observation (every weight 0) are not kept: the map reads them as unobserved
either way. Host memory grows with the observed surface; nothing is dropped while it lasts (when
it runs out the blocks stay on the device, `host_memory_full` counts it, and the frames that then
find the pool full drop blocks, counted as ever).
Should a frame still allocate a block afresh while its copy waits in host memory (a view beyond
the margin), the two are merged when the block next leaves (weighted TSDF average) and counted in
`swap_conflicts`.
"""
from __future__ import annotations

import time
from typing import Optional

import numpy as np

from ..camera import Intrinsics
from .host_blocks import HostBlocks, pack_keys
from .view import blocks_in_view

HIGH_WATER = 0.9
LOW_WATER = 0.6
VIEW_MARGIN_TRUNCATIONS = 4.0  # the view's margin: this many truncations plus two voxels


class BlockStreamer:
    """The host side of a SparseTSDFVolume's streaming (see the module docstring)."""

    def __init__(self, native, voxel_size_m: float, truncation_m: float, max_weight: float, color: bool) -> None:
        self._native = native
        self._voxel_size_m = voxel_size_m
        self._margin_m = VIEW_MARGIN_TRUNCATIONS * truncation_m + 2.0 * voxel_size_m
        self._max_weight = max_weight
        self.host = HostBlocks(color)
        self.swapped_out = 0  # blocks moved to host memory so far
        self.swapped_in = 0  # blocks brought back so far
        self.empty_released = 0  # blocks without an observation released instead of kept
        self.overflow_views = 0  # views whose blocks did not all fit the device budget
        self.conflicts = 0  # blocks allocated afresh while their copy waited in host memory (merged)
        self.host_full = 0  # evictions refused because host memory ran out
        self.last_ms: dict[str, float] = {}

    def reset(self) -> None:
        self.host.clear()
        self.swapped_out = self.swapped_in = self.empty_released = self.overflow_views = self.conflicts = 0
        self.host_full = 0
        self.last_ms = {}

    def prepare(self, intrinsics: Intrinsics, T_world_cam: np.ndarray, max_depth_m: float) -> None:
        m = self._native.map
        cap = int(m.max_capacity)
        self.last_ms = {}
        incoming = np.zeros((0, 3), np.int32)
        if len(self.host):
            held = self.host.keys()
            incoming = held[blocks_in_view(held, self._voxel_size_m, intrinsics, T_world_cam, max_depth_m,
                                           self._margin_m)]
        headroom = 2 * int(self._native.headroom)
        if int(m.allocated) + len(incoming) + headroom > HIGH_WATER * cap:
            start = time.perf_counter()
            self._evict(intrinsics, T_world_cam, max_depth_m, len(incoming), headroom, cap)
            self.last_ms["swap_out"] = 1e3 * (time.perf_counter() - start)
        if len(incoming):
            start = time.perf_counter()
            self._bring_back(incoming, cap, T_world_cam)
            self.last_ms["swap_in"] = 1e3 * (time.perf_counter() - start)

    def _evict(self, intrinsics, T_world_cam, max_depth_m, incoming: int, headroom: int, cap: int) -> None:
        m, native = self._native.map, self._native
        keys = np.asarray(m.download_keys(), np.int32).reshape(-1, 3)
        last = np.asarray(m.download_last_frame(), np.uint32)
        out_of_view = np.flatnonzero(~blocks_in_view(keys, self._voxel_size_m, intrinsics, T_world_cam,
                                                     max_depth_m, self._margin_m))
        target = max(int(LOW_WATER * cap) - incoming - headroom, 0)
        count = min(len(keys) - target, len(out_of_view))
        if count <= 0:
            return
        oldest = out_of_view[np.argsort(last[out_of_view], kind="stable")[:count]]
        slots = np.sort(oldest).astype(np.uint32)
        out_keys, tsdf, color, _ = native.download_blocks(slots)
        observed = np.any(tsdf >> 16, axis=1)  # some voxel has a weight
        held = self.host.contains(out_keys)
        if np.any(held):
            self.conflicts += int(held.sum())
            old_tsdf, old_color = self.host.take(out_keys[held])
            tsdf[held], merged_color = merge_blocks(old_tsdf, old_color, tsdf[held],
                                                    None if color is None else color[held], self._max_weight)
            if color is not None:
                color[held] = merged_color
            observed |= held
        try:
            self.host.put(out_keys[observed], tsdf[observed], None if color is None else color[observed])
        except MemoryError:  # host memory is spent: the blocks stay on the device, new ones are refused
            self.host_full += 1
            return
        native.remove_blocks(slots)
        self.swapped_out += int(observed.sum())
        self.empty_released += int(len(slots) - observed.sum())

    def _bring_back(self, incoming: np.ndarray, cap: int, T_world_cam: np.ndarray) -> None:
        device = np.asarray(self._native.map.download_keys(), np.int32).reshape(-1, 3)
        on_device = np.isin(pack_keys(incoming), pack_keys(device))
        incoming = incoming[~on_device]  # a conflict: merged when the device copy leaves
        room = cap - int(self._native.map.allocated)
        if room < len(incoming):  # the budget cannot hold this view: the nearest fit, counted
            self.overflow_views += 1
            centres = (incoming + 0.5) * 8 * self._voxel_size_m
            near = np.argsort(np.linalg.norm(centres - T_world_cam[:3, 3], axis=1), kind="stable")
            incoming = incoming[near[:max(room, 0)]]
        if len(incoming) == 0:
            return
        tsdf, color = self.host.take(incoming)
        if not self._native.insert_blocks(np.ascontiguousarray(incoming, np.int32), tsdf, color):
            self.host.put(incoming, tsdf, color)
            self.overflow_views += 1
            return
        self.swapped_in += len(incoming)

    def summary(self) -> dict:
        return {"map_host_bytes": self.host.nbytes, "swapped_out_blocks": len(self.host),
                "swap_outs": self.swapped_out, "swap_ins": self.swapped_in,
                "empty_blocks_released": self.empty_released, "budget_overflow_views": self.overflow_views,
                "swap_conflicts": self.conflicts, "host_memory_full": self.host_full}

    def host_blocks(self) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
        """(keys, tsdf, color) of every block in host memory (copies)."""
        keys = self.host.keys()
        tsdf, color = self.host.get(keys)
        return keys, tsdf, color


def merge_blocks(tsdf_a: np.ndarray, color_a: Optional[np.ndarray], tsdf_b: np.ndarray,
                 color_b: Optional[np.ndarray], max_weight: float):
    """Two packed versions of the same blocks ((N, 512) uint32 each) as one: per voxel the
    weighted mean TSDF and the summed weight (capped), the colour of the heavier."""
    from ..voxel_grid import pack_voxels, unpack_voxels

    ta, wa = unpack_voxels(tsdf_a, max_weight)
    tb, wb = unpack_voxels(tsdf_b, max_weight)
    w = wa + wb
    t = np.where(w > 0, (ta * wa + tb * wb) / np.maximum(w, 1e-12), ta)
    merged = pack_voxels(t.astype(np.float32), np.minimum(w, max_weight).astype(np.float32), max_weight)
    color = None if color_a is None else np.where(wa >= wb, color_a, color_b)
    return merged.reshape(tsdf_a.shape), color
