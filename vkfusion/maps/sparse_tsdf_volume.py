"""SparseTSDFVolume: the sparse map, voxel blocks allocated on the GPU where depth is observed.

The world is cut into blocks of 8^3 voxels (the world origin is a voxel corner: world voxel
(i, j, k) has its centre at ((i, j, k) + 0.5) * voxel_size_m). Each integration allocates the
blocks its truncation band reaches (in a GPU hash from block coordinates to pool slots) and fuses
them with the dense map's rule; the scene has no edge (block coordinates are 32-bit integers, far
beyond +-100 m at any voxel size >= 2 mm) and memory follows the observed surface. The pool grows
when it fills, up to 4 pages of `page_blocks` blocks (by default as many as one buffer holds on
the device: 65536 blocks, 128 MiB of TSDF, on lavapipe; 2^20 blocks, 2 GiB, where the device's
storage buffer range is 4 GiB), `block_capacity` blocks or what `device_budget_bytes` allows (the
map never holds more device memory than that). Blocks out
of view move to host memory and come back when a view can reach them again (`prepare_view`,
vkfusion.maps.streaming), so a building fits any budget that holds one view. When a frame's blocks
cannot fit even so, those that do not fit are not fused and are counted (`dropped_blocks`,
`map_full`), never silently. Meshes are extracted in chunks of blocks (vkfusion.maps.mesh_chunks),
device and host blocks alike, and `export_mesh` streams them into a PLY file. Native side:
native/stages/sparse_tsdf_volume.hpp and block_map.hpp; values and rules as vkfusion.maps.base.
"""
from __future__ import annotations

from typing import Any, Optional

import numpy as np

from .. import _native
from ..checks import check_positive
from ..config import DEFAULT_INITIAL_BLOCKS, DEFAULT_MAX_WEIGHT, default_truncation_m
from ..errors import DataError
from ..io.files import atomic_output
from ..io.map_file import MAP_FORMAT_VERSION, read_map_file
from ..voxel_grid import EMPTY_VOXEL, unpack_colors, unpack_voxels
from .base import PathLike, TSDFMap
from .host_blocks import lookup
from .streaming import BlockStreamer

BLOCK_SIZE = 8  # voxels per block edge
BLOCK_VOXELS = BLOCK_SIZE**3
LOAD_TO_DEVICE = 0.5  # load(): the blocks go to the device when at most this share of its capacity


class SparseTSDFVolume(TSDFMap):
    """Sparse voxel-block TSDF on the GPU (optionally with per-voxel RGB).

    voxel_size_m: voxel edge in metres. truncation_m: TSDF truncation (None: 4 voxels, at least
    2.5 cm, as FusionConfig). max_weight: cap of the running weights. color: keep an RGB colour
    per voxel. block_capacity: the most blocks the map may hold (None: as many as the device's
    memory and 4 pool pages allow). initial_blocks: pool capacity at construction and after
    reset (it grows as needed; None = vkfusion.config.DEFAULT_INITIAL_BLOCKS). device: Vulkan
    device index, name substring or Context. max_deferred_requests: the most block requests an
    allocation round may put off to the next one (contended hash entries; None: as many as a
    storage buffer holds); requests beyond it are dropped and counted in `dropped_blocks`.
    device_budget_bytes: the most device memory the map may hold (pool, colour, hash, lists; None:
    no budget but 4 pool pages and the device); ValueError below what 1024 blocks need.
    page_blocks: blocks per pool page, a power of two (None: as many as one storage buffer holds on
    the device; smaller pages only spread a small map over several pages, as tests do); ValueError
    when it is not a power of two or exceeds one buffer.
    """

    kind = "sparse"

    def __init__(self, voxel_size_m: float, truncation_m: Optional[float] = None,
                 max_weight: float = DEFAULT_MAX_WEIGHT, color: bool = False,
                 block_capacity: Optional[int] = None, device=None, initial_blocks: Optional[int] = None,
                 max_deferred_requests: Optional[int] = None,
                 device_budget_bytes: Optional[int] = None, page_blocks: Optional[int] = None) -> None:
        super().__init__(device)
        desc = _native.SparseDesc()
        self._voxel_size_m = check_positive("voxel_size_m", voxel_size_m)
        desc.voxel_size_m = self._voxel_size_m
        desc.truncation_m = (default_truncation_m(desc.voxel_size_m) if truncation_m is None
                             else check_positive("truncation_m", truncation_m))
        desc.max_weight = check_positive("max_weight", max_weight)
        desc.color = bool(color)
        for name, value in (("block_capacity", block_capacity), ("initial_blocks", initial_blocks),
                            ("max_deferred_requests", max_deferred_requests), ("page_blocks", page_blocks)):
            if value is not None and (int(value) != value or not 1 <= value < 2**32):
                raise ValueError(f"{name} must be None or a positive integer, got {value!r}")
        desc.initial_blocks = DEFAULT_INITIAL_BLOCKS if initial_blocks is None else int(initial_blocks)
        if block_capacity is not None:
            desc.max_blocks = int(block_capacity)
            desc.initial_blocks = min(desc.initial_blocks, int(block_capacity))
        desc.max_deferred = 0 if max_deferred_requests is None else int(max_deferred_requests)  # 0: no limit
        if device_budget_bytes is not None and (int(device_budget_bytes) != device_budget_bytes
                                                or device_budget_bytes < 1):
            raise ValueError(f"device_budget_bytes must be None or a positive integer, got {device_budget_bytes!r}")
        desc.device_budget_bytes = 0 if device_budget_bytes is None else int(device_budget_bytes)  # 0: none
        desc.page_blocks = 0 if page_blocks is None else int(page_blocks)  # 0: one buffer's worth
        self._native = _native.SparseTsdfVolume(self._ctx, desc)
        self._native.set_caller_makes_room(device_budget_bytes is not None)  # blocks stream rather than drop
        self._streamer = BlockStreamer(self._native, self._voxel_size_m, desc.truncation_m, desc.max_weight, desc.color)
        self._peak_bytes = self.memory_bytes

    # -- properties -------------------------------------------------------------------------
    @property
    def voxel_size_m(self) -> float:
        return self._voxel_size_m

    @property
    def truncation_m(self) -> float:
        return float(self._native.desc.truncation_m)

    @property
    def max_weight(self) -> float:
        return float(self._native.desc.max_weight)

    @property
    def has_color(self) -> bool:
        return bool(self._native.desc.color)

    @property
    def block_capacity(self) -> int:
        """The most blocks the map may hold."""
        return int(self._native.map.max_capacity)

    @property
    def page_blocks(self) -> int:
        """Blocks per pool page (the pool has at most 4 pages)."""
        return int(self._native.map.page_blocks)

    @property
    def capacity_bytes(self) -> int:
        """Device bytes of the map at `block_capacity` blocks: the budget, unless 4 pages of
        `page_blocks` hold fewer blocks than it allows (or block_capacity is smaller)."""
        m = self._native.map
        return int(m.fixed_bytes + m.max_capacity * m.slot_bytes)

    @property
    def allocated_blocks(self) -> int:
        """Blocks allocated so far (as of the last integration)."""
        return int(self._native.map.allocated)

    @property
    def memory_bytes(self) -> int:
        """Bytes of device memory the map holds now (pool, colour, hash, neighbourhood, lists)."""
        return int(self._native.map.memory_bytes)

    @property
    def peak_memory_bytes(self) -> int:
        """The most device memory the map held, sampled after every integration and swap."""
        return self._peak_bytes

    @property
    def device_budget_bytes(self) -> Optional[int]:
        """The map's device memory budget in bytes (None: none)."""
        return int(self._native.desc.device_budget_bytes) or None

    @property
    def host_memory_bytes(self) -> int:
        """Bytes of host memory holding the blocks moved out of the device."""
        return self._streamer.host.nbytes

    @property
    def host_blocks(self) -> int:
        """Blocks waiting in host memory."""
        return len(self._streamer.host)

    @property
    def dropped_blocks(self) -> int:
        """Block requests dropped because the map could not grow: new blocks the pool refused, and
        requests a full deferred list dropped when the lists could not grow (a block refused in
        several frames, allocation rounds or requests counts each time); 0 while everything fits."""
        return int(self._native.dropped_blocks)

    @property
    def map_full(self) -> bool:
        """True once an integration could not allocate or list every block it reached."""
        return self.dropped_blocks > 0

    @property
    def native(self) -> "_native.SparseTsdfVolume":
        """The native vkf::SparseTsdfVolume (record_* methods for the pipeline)."""
        return self._native

    def block_keys(self) -> np.ndarray:
        """(N, 3) int32 block coordinates of the blocks on the device in slot order (block b holds
        world voxels 8 b .. 8 b + 7)."""
        return np.asarray(self._native.map.download_keys(), np.int32).reshape(-1, 3)

    def all_block_keys(self) -> np.ndarray:
        """(N, 3) int32 coordinates of every block, on the device (first, in slot order) or in host
        memory."""
        return np.concatenate([self.block_keys(), self._streamer.host.keys()])

    def blocks(self, keys: np.ndarray, device_keys: Optional[np.ndarray] = None
               ) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """(tsdf (N, 512) uint32, color (N, 512) uint32 or None) packed voxels of the blocks with
        the given (N, 3) coordinates, wherever they are; unallocated blocks read as empty.
        device_keys: `block_keys()` when the caller already has them (it reads them otherwise)."""
        keys = np.asarray(keys, np.int32).reshape(-1, 3)
        tsdf = np.full((len(keys), BLOCK_VOXELS), EMPTY_VOXEL, np.uint32)
        color = np.zeros((len(keys), BLOCK_VOXELS), np.uint32) if self.has_color else None
        slot = lookup(self.block_keys() if device_keys is None else device_keys, keys)
        on_device = slot >= 0
        if np.any(on_device):
            _, t, c, _ = self._native.download_blocks(slot[on_device].astype(np.uint32))
            tsdf[on_device] = t
            if color is not None:
                color[on_device] = c
        held = ~on_device
        held[held] = self._streamer.host.contains(keys[held])
        if np.any(held):
            t, c = self._streamer.host.get(keys[held])
            tsdf[held] = t
            if color is not None:
                color[held] = c
        return tsdf, color

    def bounds_m(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """World box (lo, hi) of every block (device and host) in metres, None while there is none."""
        keys = self.all_block_keys()
        if len(keys) == 0:
            return None
        side = BLOCK_SIZE * self.voxel_size_m
        return keys.min(axis=0) * side, (keys.max(axis=0) + 1) * side

    def summary(self) -> dict[str, Any]:
        out = {"map": self.kind, "voxel_size_m": self.voxel_size_m, "allocated_blocks": self.allocated_blocks,
               "map_memory_bytes": self.memory_bytes, "map_device_bytes_peak": self.peak_memory_bytes,
               "map_budget_bytes": self.device_budget_bytes, "block_capacity": self.block_capacity,
               "map_capacity_bytes": self.capacity_bytes, "page_blocks": self.page_blocks,
               "map_full": self.map_full, "dropped_blocks": self.dropped_blocks, **self._streamer.summary()}
        return out

    # -- streaming --------------------------------------------------------------------------
    def prepare_view(self, intrinsics, T_world_cam: np.ndarray, max_depth_m: float,
                     depth_m=None) -> dict[str, float]:
        """Before integrating or raycasting from T_world_cam ((4, 4) camera-to-world) with
        `intrinsics` up to camera depth max_depth_m: brings back the blocks in host memory the view
        can reach, moving blocks out of view to host memory first when the budget needs room
        (vkfusion.maps.streaming). depth_m: the depth image integrated from this view (and the
        tracking raycast's hint), (H, W) metres with 0 = invalid, or a callable returning it (read
        only when blocks may move); with it, blocks hidden behind the measured surface count as out
        of view. None for a view without one (a raycast without a hint). Returns the ms spent
        ({"swap_out": ..., "swap_in": ...}, each only when it ran)."""
        self._streamer.prepare(intrinsics, np.asarray(T_world_cam, np.float64), float(max_depth_m), depth_m)
        self._peak_bytes = max(self._peak_bytes, self.memory_bytes)
        return dict(self._streamer.last_ms)

    @property
    def absorbs_after_integration(self) -> bool:
        return len(self._streamer.host) > 0

    def absorb_new_blocks(self) -> dict[str, float]:
        return self._streamer.absorb()

    # -- the pipeline side ------------------------------------------------------------------
    def record_integrate(self, stream, depth_m, color, width, height, intrinsics, T_world_cam, weighting) -> None:
        self._native.record_integrate(stream, depth_m, color, width, height, intrinsics, T_world_cam, weighting)

    def finish_integration(self) -> bool:
        done = bool(self._native.finish_integration())
        if not done and self._native.room_needed:  # the budget is spent: blocks out of this frame leave
            if not self._streamer.make_room(int(self._native.room_needed)):
                self._native.drop_refused()
                done = True
        self._peak_bytes = max(self._peak_bytes, self.memory_bytes)
        return done

    def record_raycast(self, stream, targets, intrinsics, T_world_cam, min_depth_m, max_depth_m, hint_depth_m=None,
                       hint_window_m=0.0) -> None:
        self._native.record_raycast(stream, targets, intrinsics, T_world_cam, min_depth_m, max_depth_m, hint_depth_m,
                                    hint_window_m)

    def record_render(self, stream, targets, camera, mode, light_dir, headlight) -> None:
        self._native.record_render(stream, targets, camera, mode, light_dir, headlight)

    def record_reset(self, stream) -> None:
        self._native.reset()
        self._streamer.reset()
        self._peak_bytes = self.memory_bytes

    # -- host access ------------------------------------------------------------------------
    def _gather(self, origin_m, shape, color: bool) -> np.ndarray:
        first, dims = self._region_origin(origin_m, shape)
        if np.any(np.abs(first) >= 2**31 - 2 * max(dims)):
            raise ValueError(f"origin_m {origin_m!r} is beyond the map's coordinates")
        flat = self._native.gather(tuple(int(v) for v in first), dims, color)
        return np.asarray(flat, np.uint32).reshape(dims[::-1]).transpose(2, 1, 0)

    def tsdf_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z) float32 TSDF in [-1, 1] of the voxels whose centres are
        origin + (i + 0.5, j + 0.5, k + 0.5) * voxel_size_m, origin = origin_m rounded to the
        nearest voxel corner (a multiple of voxel_size_m); +1 where never observed. shape: one or
        three positive ints (each x-y slice at most 4194240 voxels)."""
        return unpack_voxels(self._gather(origin_m, shape, False), self.max_weight)[0]

    def weight_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z) float32 weights in [0, max_weight] of the voxels of `tsdf_region`."""
        return unpack_voxels(self._gather(origin_m, shape, False), self.max_weight)[1]

    def color_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z, 3) uint8 RGB of the voxels of `tsdf_region` (0 where never coloured)."""
        if not self.has_color:
            raise ValueError("this map was created with color=False")
        return unpack_colors(self._gather(origin_m, shape, True))

    def _all_blocks(self) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
        """(keys, tsdf, color) of every block: the device's in slot order, then the host's."""
        m = self._native.map
        tsdf = [np.asarray(m.download_tsdf(), np.uint32).reshape(-1, BLOCK_VOXELS)]
        color = [np.asarray(m.download_color(), np.uint32).reshape(-1, BLOCK_VOXELS)] if self.has_color else None
        keys, host_tsdf, host_color = self._streamer.host_blocks()
        tsdf.append(host_tsdf)
        if color is not None:
            color.append(host_color)
        return (np.concatenate([self.block_keys(), keys]), np.concatenate(tsdf),
                None if color is None else np.concatenate(color))

    def save(self, path: PathLike, **extra: Any) -> None:
        """Write the whole map (device and host blocks) to one .npz: metadata (map, voxel_size_m,
        truncation_m, max_weight, color, device_budget_bytes: 0 = none), block_keys (N, 3) int32
        and the packed voxels tsdf_packed (N, 512) uint32 (and, with colour, color_packed; local
        voxel index x + 8 (y + 8 z)); `extra` arrays are stored too (KinectFusion's state)."""
        keys, tsdf, color = self._all_blocks()
        arrays = dict(map=self.kind, voxel_size_m=self.voxel_size_m, truncation_m=self.truncation_m,
                      max_weight=self.max_weight, color=self.has_color,
                      device_budget_bytes=self.device_budget_bytes or 0, block_keys=keys, tsdf_packed=tsdf,
                      format_version=MAP_FORMAT_VERSION, **extra)
        if color is not None:
            arrays["color_packed"] = color
        with atomic_output(path) as tmp, open(tmp, "wb") as f:  # a file object: no ".npz" appended
            np.savez_compressed(f, **arrays)

    @classmethod
    def load(cls, path: PathLike, device=None, block_capacity: Optional[int] = None,
             device_budget_bytes: Optional[int] = None) -> "SparseTSDFVolume":
        """Map written by save() (device_budget_bytes None: the file's); the blocks go to the device
        when they fit well within its budget, else to host memory, from where views bring them back.
        DataError naming the file and the field for anything a map file cannot hold
        (vkfusion.io.map_file)."""
        f = read_map_file(path)
        if "map" not in f or str(f["map"]) != "sparse":
            raise DataError(path, "holds a dense map, not a sparse one")
        if device_budget_bytes is None and "device_budget_bytes" in f:
            device_budget_bytes = int(f["device_budget_bytes"]) or None
        n = len(f["block_keys"])
        vol = cls(float(f["voxel_size_m"]), float(f["truncation_m"]), float(f["max_weight"]), bool(f["color"]),
                  block_capacity, device, initial_blocks=max(1, min(n, DEFAULT_INITIAL_BLOCKS)),
                  device_budget_bytes=device_budget_bytes)
        keys = np.ascontiguousarray(f["block_keys"], np.int32)
        tsdf = np.ascontiguousarray(f["tsdf_packed"], np.uint32)
        color = np.ascontiguousarray(f["color_packed"], np.uint32) if vol.has_color else None
        if len(keys) <= LOAD_TO_DEVICE * vol.block_capacity:
            vol._native.upload(keys.ravel(), tsdf.ravel(), None if color is None else color.ravel())
        else:
            vol._streamer.host.put(keys, tsdf, color)
        return vol

    def extract_mesh(self, min_weight: float = 0.0):
        """Triangle mesh of the zero level set (GPU marching cubes over every block, device and
        host, welded across block seams) as a trimesh.Trimesh; cells with a corner of weight <=
        min_weight (in [0, max_weight)) are left out. A map with blocks in host memory, or whose
        mesh exceeds one device buffer, is meshed chunk by chunk (vkfusion.maps.mesh_chunks);
        `export_mesh` writes meshes of any size without holding them."""
        import trimesh

        from ..marching_cubes import _check_min_weight, extract_sparse_mesh
        from .mesh_chunks import mesh_pieces

        _check_min_weight(min_weight, self.max_weight)
        if self.host_blocks == 0:
            try:
                return extract_sparse_mesh(self._native.map, min_weight)
            except ValueError as exc:
                if "maxStorageBufferRange" not in str(exc):
                    raise
        pieces = list(mesh_pieces(self, min_weight))
        cat = lambda name: np.concatenate([getattr(p, name) for p in pieces])  # noqa: E731
        if not pieces:
            return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), process=False)
        colors = None
        if self.has_color:
            colors = cat("colors").view(np.uint8).reshape(-1, 4)[:, :3]
        return trimesh.Trimesh(vertices=cat("positions").astype(np.float64), faces=cat("triangles"),
                               vertex_normals=cat("normals").astype(np.float64), vertex_colors=colors, process=False)

    def export_mesh(self, path: PathLike, min_weight: float = 0.0, color: Optional[bool] = None) -> tuple[int, int]:
        """Write the mesh of `extract_mesh` to `path` as a binary PLY, chunk by chunk (any size: no
        buffer holds the whole mesh, on the device or the host); color None = the map's. Returns
        (vertices, triangles). The file appears only when complete."""
        from ..io.ply_stream import PlyStream
        from ..marching_cubes import _check_min_weight
        from .mesh_chunks import mesh_pieces

        _check_min_weight(min_weight, self.max_weight)
        with PlyStream(path, self.has_color if color is None else color and self.has_color) as ply:
            for piece in mesh_pieces(self, min_weight):
                ply.add(piece.positions, piece.normals, piece.colors, piece.triangles)
        return ply.vertices, ply.faces
