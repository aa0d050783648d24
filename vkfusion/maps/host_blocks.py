"""HostBlocks: voxel blocks of the sparse map kept in host memory while they are out of view.

Rows of numpy arrays keyed by block coordinate: keys (N, 3) int32, packed voxels (N, 512) uint32
(vkfusion.voxel_grid layout, local voxel index x + 8 (y + 8 z)) and, for a map with colour,
packed colours (N, 512) uint32. Rows freed by `take` are reused; the arrays double when full, so
host memory follows the observed surface. A hash from each packed key to its row finds a block in
O(1), so `put`, `get`, `take`, `contains` and `len` cost what the blocks they touch cost, not what
the store holds. Block coordinates must lie within +-2^20 (packed into one int64 per key).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..io.map_file import BLOCK_VOXELS, KEY_RANGE  # |block coordinate| < KEY_RANGE


def pack_keys(keys: np.ndarray) -> np.ndarray:
    """(N,) int64 of (N, 3) int block coordinates (each within +-KEY_RANGE)."""
    k = np.asarray(keys, np.int64).reshape(-1, 3)
    if len(k) and (np.abs(k).max() >= KEY_RANGE):
        raise ValueError(f"block coordinates beyond +-{KEY_RANGE} cannot be kept in host memory")
    k = k + KEY_RANGE
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]


def find_rows(sorted_packed: np.ndarray, rows: np.ndarray, packed: np.ndarray) -> np.ndarray:
    """rows[i] for each packed key equal to sorted_packed[i] (ascending), -1 where absent."""
    if len(sorted_packed) == 0:
        return np.full(len(packed), -1, np.int64)
    at = np.minimum(np.searchsorted(sorted_packed, packed), len(sorted_packed) - 1)
    return np.where(sorted_packed[at] == packed, rows[at], -1)


def lookup(table_keys: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """(N,) int64 row of each of the (N, 3) keys in the (M, 3) table_keys, -1 where absent."""
    table = pack_keys(table_keys)
    order = np.argsort(table, kind="stable")
    return find_rows(table[order], order, pack_keys(keys))


class HostBlocks:
    """Blocks in host memory (see the module docstring). color: keep colours as well."""

    def __init__(self, color: bool) -> None:
        self.color = bool(color)
        self._keys = np.zeros((0, 3), np.int32)
        self._tsdf = np.zeros((0, BLOCK_VOXELS), np.uint32)
        self._rgb = np.zeros((0, BLOCK_VOXELS), np.uint32) if color else None
        self._packed = np.zeros(0, np.int64)
        self._live = np.zeros(0, bool)
        self._free: list[int] = []
        self._rows: dict[int, int] = {}  # packed key -> row of every held block

    def __len__(self) -> int:
        return len(self._rows)

    @property
    def nbytes(self) -> int:
        """Host bytes held by the arrays (their capacity, free rows included)."""
        arrays = [self._keys, self._tsdf, self._packed, self._live] + ([self._rgb] if self.color else [])
        return int(sum(a.nbytes for a in arrays))

    def keys(self) -> np.ndarray:
        """(N, 3) int32 coordinates of the blocks held (scans the store: for whole-map work)."""
        return self._keys[self._live]

    def _lookup(self, packed: np.ndarray) -> np.ndarray:
        """Rows of the packed keys, -1 where not held."""
        get = self._rows.get
        return np.fromiter((get(k, -1) for k in packed.tolist()), np.int64, len(packed))

    def contains(self, keys: np.ndarray) -> np.ndarray:
        """(N,) bool: which of the (N, 3) block coordinates are held."""
        return self._lookup(pack_keys(keys)) >= 0

    def _grow(self, rows: int) -> None:
        cap = len(self._live)
        new = max(rows, 2 * cap, 1024)
        self._keys = np.resize(self._keys, (new, 3))
        self._tsdf = np.resize(self._tsdf, (new, BLOCK_VOXELS))
        if self.color:
            self._rgb = np.resize(self._rgb, (new, BLOCK_VOXELS))
        self._packed = np.resize(self._packed, new)
        live = np.zeros(new, bool)
        live[:cap] = self._live
        self._live = live
        self._free.extend(range(new - 1, cap - 1, -1))

    def put(self, keys: np.ndarray, tsdf: np.ndarray, color: Optional[np.ndarray]) -> None:
        """Keep blocks: keys (N, 3) int32 not held yet, tsdf (N, 512) uint32, color (N, 512) uint32
        (None without colour)."""
        n = len(keys)
        if n == 0:
            return
        packed = pack_keys(keys)
        if np.any(self._lookup(packed) >= 0) or len(np.unique(packed)) != n:
            raise ValueError("HostBlocks.put: a block is already held")
        if len(self._free) < n:
            self._grow(len(self._live) + n - len(self._free))
        rows = np.array(self._free[-n:][::-1], np.int64)
        del self._free[-n:]
        self._keys[rows] = keys
        self._tsdf[rows] = tsdf
        if self.color:
            self._rgb[rows] = color
        self._packed[rows] = packed
        self._live[rows] = True
        self._rows.update(zip(packed.tolist(), rows.tolist()))

    def get(self, keys: np.ndarray) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """(tsdf (N, 512), color (N, 512) or None) of held blocks (KeyError when one is not)."""
        rows = self._lookup(pack_keys(keys))
        if np.any(rows < 0):
            raise KeyError("HostBlocks.get: a block is not held")
        return self._tsdf[rows], (self._rgb[rows] if self.color else None)

    def take(self, keys: np.ndarray) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """As `get`, and forget those blocks."""
        rows = self._lookup(pack_keys(keys))
        if np.any(rows < 0):
            raise KeyError("HostBlocks.take: a block is not held")
        out = self._tsdf[rows].copy(), (self._rgb[rows].copy() if self.color else None)
        self._live[rows] = False
        self._free.extend(rows.tolist())
        for k in self._packed[rows].tolist():
            del self._rows[k]
        return out

    def clear(self) -> None:
        self.__init__(self.color)
