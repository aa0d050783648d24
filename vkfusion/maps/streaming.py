"""BlockStreamer: moves the sparse map's blocks between device and host memory between frames.

Before each frame (SparseTSDFVolume.prepare_view) the streamer takes the view's reach
(vkfusion.maps.view.blocks_in_view: the frustum to the depth limit, grown by VIEW_MARGIN: the
world boxes block_request.comp bounds the truncation band's pieces by reach up to about
2 sqrt(3) truncations beyond it; with the frame's depth image, less what is hidden behind the
measured surface).
- When the reach fits the budget, the blocks of it that wait in host memory come back to the
  device, where integration and the tracking raycast find them exactly as they left (bit for bit:
  the voxels are copied, the hash and neighbourhood rebuilt). When the pool, with those and the
  headroom a frame needs (the most blocks one frame has allocated, twice), would pass HIGH_WATER of
  the most blocks the device budget allows, the blocks out of reach that were seen least recently
  move to host memory until the pool is down to LOW_WATER.
- When it does not (fine voxels, deep views: counted in `budget_overflow_views`), nothing comes
  back ahead of the frame. When the pool, with room for twice the most fresh blocks of the last
  RECENT_FRAMES frames and the stored ones the last frame brought back, would pass HIGH_WATER,
  blocks move out, those out of reach first, then the least recently requested, down to
  HIGH_WATER - OVERFLOW_STEP less that room. Should the frame's integration still find the pool
  full, `make_room` moves out blocks the frame has not requested and the integration is repeated
  for the blocks still missing (only when none can leave are they dropped and counted). The blocks
  the integration allocated afresh while a copy waits in host memory are then merged with it
  (`absorb`, before the tracking raycast): the weighted mean of the stored voxel and the frame's
  observation, with the free-space rule of tsdf_update.glsl, is what integrating into the stored
  block gives, up to the 16-bit rounding of the observation. The raycast then misses only blocks
  near the surface that the frame did not request.
Blocks that hold no observation (every weight 0) are not kept: the map reads them as unobserved
either way. Host memory grows with the observed surface; nothing is dropped while it lasts (when
it runs out the blocks stay on the device, `host_memory_full` counts it, and the frames that then
find the pool full drop blocks, counted as ever).
A block found on the device and in host memory at once when it leaves (a frame integrated without
`absorb`) is merged the same way and counted in `swap_conflicts`.
"""
from __future__ import annotations

import time
from collections import deque
from typing import Callable, Optional, Union

import numpy as np

from ..camera import Intrinsics
from .host_blocks import HostBlocks, lookup, pack_keys
from .view import DepthTiles, blocks_in_view

HIGH_WATER = 0.9
LOW_WATER = 0.6
OVERFLOW_STEP = 0.1  # a view that overflows the budget frees at least this share of it when it evicts
RECENT_FRAMES = 30  # the room kept for fresh blocks is twice the most of the last this many frames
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
        self._view: Optional[_View] = None  # the view of the last prepare()
        self._allocated_before = 0  # blocks on the device when the coming integration starts
        self._keys_before: Optional[np.ndarray] = None  # their keys (absorb), when host memory holds blocks
        self._recent_new: deque[int] = deque(maxlen=RECENT_FRAMES)  # fresh blocks of the last integrations
        self._last_absorbed = 0  # stored blocks the last integration brought back (absorb)
        self._room_ms = 0.0  # ms make_room spent during the coming integration

    def reset(self) -> None:
        self.host.clear()
        self.swapped_out = self.swapped_in = self.empty_released = self.overflow_views = self.conflicts = 0
        self.host_full = 0
        self.last_ms = {}
        self._recent_new.clear()
        self._last_absorbed = 0

    def prepare(self, intrinsics: Intrinsics, T_world_cam: np.ndarray, max_depth_m: float,
                depth_m: Union[None, np.ndarray, Callable[[], np.ndarray]] = None) -> None:
        """depth_m: the view's (H, W) depth image in metres, 0 = invalid (or a callable giving it,
        called only when host memory holds blocks or the pool needs room); None when the view has
        no measured depth (the frustum test alone)."""
        m = self._native.map
        cap, headroom = int(m.max_capacity), 2 * int(self._native.headroom)
        self.last_ms = {}
        self._view = _View(self._voxel_size_m, intrinsics, T_world_cam, max_depth_m, self._margin_m, depth_m)
        self._allocated_before, self._keys_before, self._room_ms = int(m.allocated), None, 0.0
        if not len(self.host) and int(m.allocated) + headroom <= HIGH_WATER * cap:
            return
        keys = np.asarray(m.download_keys(), np.int32).reshape(-1, 3)
        reach = self._view.reaches(keys)
        incoming = np.zeros((0, 3), np.int32)
        if len(self.host):
            held = self.host.keys()
            incoming = held[self._view.reaches(held)]
            incoming = incoming[~np.isin(pack_keys(incoming), pack_keys(keys))]
        reserve = 2 * int(self._native.max_new_per_frame)  # room for the frame's new blocks
        if int(reach.sum()) + len(incoming) + reserve <= cap:
            self._prepare_reach(keys, reach, incoming, cap, headroom, reserve)
        else:
            self.overflow_views += 1
            self._prepare_overflow(keys, reach, incoming, cap, reserve, T_world_cam, depth_m is None)
        self._allocated_before = int(m.allocated)
        if len(self.host):
            moved = self.last_ms.keys() & {"swap_out", "swap_in"}
            self._keys_before = np.asarray(m.download_keys(), np.int32).reshape(-1, 3) if moved else keys

    def _prepare_reach(self, keys, reach, incoming, cap: int, headroom: int, reserve: int) -> None:
        """The reach fits: room out of it, then every stored block of it back (exact)."""
        if len(keys) + len(incoming) + headroom > HIGH_WATER * cap:
            out = np.flatnonzero(~reach)
            self._timed("swap_out", self._evict, keys, out, int(LOW_WATER * cap) - len(incoming) - headroom)
        if len(incoming):
            self._timed("swap_in", self._bring_back, incoming, cap - reserve)

    def _prepare_overflow(self, keys, reach, incoming, cap: int, reserve: int, T_world_cam, no_depth: bool) -> None:
        """The reach does not fit: room for the frame; stored blocks come back only through absorb
        (or, for a view without depth that no integration follows, the nearest that fit)."""
        # room for two frames' fresh blocks and for as many stored ones as the last frame brought back
        spare = 2 * max(self._recent_new, default=int(self._native.headroom)) + self._last_absorbed
        if len(keys) + spare > HIGH_WATER * cap:
            target = int((HIGH_WATER - OVERFLOW_STEP) * cap) - spare
            self._timed("swap_out", self._evict_in_order, keys, reach, target, 2 * self._native.frame + 2)
        if no_depth and len(incoming):
            centres = (incoming + 0.5) * 8 * self._voxel_size_m
            near = np.argsort(np.linalg.norm(centres - T_world_cam[:3, 3], axis=1), kind="stable")
            room = max(cap - int(self._native.map.allocated) - reserve, 0)
            self._timed("swap_in", self._bring_back, incoming[near[:room]], cap - reserve)

    def make_room(self, needed: int) -> bool:
        """During an integration that found the pool full (and the budget spent): moves blocks this
        frame did not request to host memory, out of the view's reach first, then least recently
        requested, `needed` and a step of OVERFLOW_STEP of the pool more. False when none could go
        (every block is this frame's, or host memory is spent)."""
        m = self._native.map
        start = time.perf_counter()
        keys = np.asarray(m.download_keys(), np.int32).reshape(-1, 3)
        reach = self._view.reaches(keys) if self._view is not None else np.zeros(len(keys), bool)
        want = int(needed) + 2 * max(self._recent_new, default=0) + int(OVERFLOW_STEP * int(m.max_capacity))
        before = int(m.allocated)
        self._evict_in_order(keys, reach, len(keys) - want, 2 * self._native.frame)
        self._room_ms += 1e3 * (time.perf_counter() - start)
        return int(m.allocated) < before

    def _timed(self, step: str, fn, *args) -> None:
        start = time.perf_counter()
        fn(*args)
        self.last_ms[step] = self.last_ms.get(step, 0.0) + 1e3 * (time.perf_counter() - start)

    def _evict_in_order(self, keys: np.ndarray, reach: np.ndarray, target: int, requested_from: int) -> None:
        """Moves out blocks last requested before `requested_from` (a last_frame value: 2 frame),
        out of reach first, then least recently requested first, until `target` are left."""
        last = np.asarray(self._native.map.download_last_frame(), np.uint32)
        free = np.flatnonzero(last < np.uint32(requested_from))
        order = np.lexsort((last[free], reach[free]))  # out of reach (False) first, then oldest
        self._evict(keys, free[order], target, ordered=True)

    def _evict(self, keys: np.ndarray, candidates: np.ndarray, target: int, ordered: bool = False) -> None:
        """Moves blocks among the slots `candidates` to host memory, least recently requested
        first (or in the given order), until `target` blocks are left on the device."""
        native = self._native
        count = min(len(keys) - max(target, 0), len(candidates))
        if count <= 0:
            return
        if not ordered:
            last = np.asarray(native.map.download_last_frame(), np.uint32)
            candidates = candidates[np.argsort(last[candidates], kind="stable")]
        slots = np.sort(candidates[:count]).astype(np.uint32)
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

    def _bring_back(self, incoming: np.ndarray, limit: int) -> None:
        """Inserts the host blocks `incoming` (none on the device) when the pool stays within limit."""
        if len(incoming) == 0:
            return
        if int(self._native.map.allocated) + len(incoming) > limit:
            self.overflow_views += 1
            return
        tsdf, color = self.host.take(incoming)
        if not self._native.insert_blocks(np.ascontiguousarray(incoming, np.int32), tsdf, color):
            self.host.put(incoming, tsdf, color)
            self.overflow_views += 1
            return
        self.swapped_in += len(incoming)

    def absorb(self) -> dict[str, float]:
        """After an integration that followed prepare(): merges each block it allocated afresh
        whose copy waits in host memory with that copy (see the module docstring). Returns the ms
        spent on it ("swap_in") and on make_room during the integration ("swap_out"), each only
        when it ran."""
        spent = {"swap_out": self._room_ms} if self._room_ms else {}
        self._room_ms = 0.0
        m, native = self._native.map, self._native
        self._last_absorbed = 0
        if self._keys_before is None or not len(self.host):
            self._recent_new.append(max(int(m.allocated) - self._allocated_before, 0))
            return spent
        start = time.perf_counter()
        keys = np.asarray(m.download_keys(), np.int32).reshape(-1, 3)
        new = np.flatnonzero(lookup(self._keys_before, keys) < 0)
        held = new[self.host.contains(keys[new])]
        if len(held):
            slots = held.astype(np.uint32)
            _, fresh, fresh_color, _ = native.download_blocks(slots)
            old, old_color = self.host.take(keys[held])
            tsdf, color = merge_blocks(old, old_color, fresh, fresh_color, self._max_weight)
            native.write_voxels(slots, np.ascontiguousarray(tsdf), None if color is None else np.ascontiguousarray(color))
            self.swapped_in += len(held)
        self._recent_new.append(len(new) - len(held))
        self._last_absorbed = len(held)
        self._keys_before = None
        spent["swap_in"] = 1e3 * (time.perf_counter() - start)
        return spent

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
    """Two packed versions of the same blocks ((N, 512) uint32 each, colour RGBA8 with its weight
    in alpha, or None) as one: a, the stored version, with b, observations made since, folded in as
    tsdf_update.glsl would have: per voxel the weighted mean TSDF, the summed weight (capped), and
    the colour's weighted mean; a free-space +1 in b leaves a voxel of a below
    FREE_SPACE_MIN_TSDF as it was (b cannot tell a +1 near the band, which the gate of
    tsdf_update.glsl holds back, from one farther out, which it lets in: the stored surface is
    forgotten from the next frame on, once the block is on the device)."""
    from ..reference.tsdf import COLOR_WEIGHT_SCALE, FREE_SPACE_MIN_TSDF
    from ..voxel_grid import pack_voxels, unpack_voxels

    ta, wa = unpack_voxels(tsdf_a, max_weight)
    tb, wb = unpack_voxels(tsdf_b, max_weight)
    wb = np.where((tb >= 1.0) & (ta < FREE_SPACE_MIN_TSDF), 0.0, wb)  # the free-space gate
    w = wa + wb
    t = np.where(w > 0, (ta * wa + tb * wb) / np.maximum(w, 1e-12), ta)
    merged = pack_voxels(t.astype(np.float32), np.minimum(w, max_weight).astype(np.float32), max_weight)
    if color_a is None:
        return merged.reshape(tsdf_a.shape), None
    ca = color_a.view(np.uint8).reshape(*color_a.shape, 4).astype(np.float64)
    cb = color_b.view(np.uint8).reshape(*color_b.shape, 4).astype(np.float64)
    cwa, cwb = ca[..., 3:] / COLOR_WEIGHT_SCALE, cb[..., 3:] / COLOR_WEIGHT_SCALE
    cw = cwa + cwb
    rgb = np.where(cw > 0, (ca[..., :3] * cwa + cb[..., :3] * cwb) / np.maximum(cw, 1e-12), ca[..., :3])
    cap = min(max_weight, 255.0 / COLOR_WEIGHT_SCALE)
    alpha = np.minimum(cw, cap) * COLOR_WEIGHT_SCALE
    rgba = np.concatenate([rgb, alpha], axis=-1)
    color = np.clip(np.rint(rgba), 0, 255).astype(np.uint8).reshape(-1).view(np.uint32).reshape(color_a.shape)
    return merged.reshape(tsdf_a.shape), color


class _View:
    """One view's reach test (vkfusion.maps.view), the depth tiles built on first use."""

    def __init__(self, voxel_size_m, intrinsics, T_world_cam, max_depth_m, margin_m, depth_m) -> None:
        self._args = (voxel_size_m, intrinsics, T_world_cam, max_depth_m, margin_m)
        self._depth_m = depth_m
        self._tiles: Optional[DepthTiles] = None

    def reaches(self, keys: np.ndarray) -> np.ndarray:
        if self._tiles is None and self._depth_m is not None:
            depth = self._depth_m() if callable(self._depth_m) else self._depth_m
            self._tiles = DepthTiles(depth)
        return blocks_in_view(keys, *self._args, depth_tiles=self._tiles)
