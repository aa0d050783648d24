"""Host side of the packed voxel layout (shaders/include/tsdf_voxel.glsl).

GPU order is linear with x fastest: index = i + X * (j + Y * k). Host arrays are (X, Y, Z)
numpy arrays indexed [i, j, k]. A packed voxel is a uint32: low 16 bits TSDF as snorm16, high
16 bits weight / max_weight as unorm16. Colour is packed RGBA8 (r in the low byte).
"""
from __future__ import annotations

import numpy as np

EMPTY_VOXEL = np.uint32(0x00007FFF)


def to_grid(linear: np.ndarray, resolution: tuple[int, int, int]) -> np.ndarray:
    """(X*Y*Z,) GPU-ordered values -> (X, Y, Z) array (a copy)."""
    X, Y, Z = resolution
    return np.ascontiguousarray(linear.reshape(Z, Y, X).transpose(2, 1, 0))


def to_linear(grid: np.ndarray) -> np.ndarray:
    """(X, Y, Z, ...) array -> GPU-ordered (X*Y*Z, ...) array (a copy)."""
    rest = grid.shape[3:]
    return np.ascontiguousarray(np.moveaxis(grid, (0, 1, 2), (2, 1, 0))).reshape((-1, *rest))


def pack_voxels(tsdf: np.ndarray, weight: np.ndarray, max_weight: float) -> np.ndarray:
    """Pack TSDF in [-1, 1] and weight in [0, max_weight] (same shape) into uint32 voxels."""
    t = np.round(np.clip(tsdf, -1.0, 1.0) * 32767.0).astype(np.int32) & 0xFFFF
    w = np.round(np.clip(weight / max_weight, 0.0, 1.0) * 65535.0).astype(np.uint32)
    return (t.astype(np.uint32) | (w << 16)).astype(np.uint32)


def unpack_voxels(packed: np.ndarray, max_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """uint32 voxels -> (tsdf float32 in [-1, 1], weight float32 in [0, max_weight])."""
    packed = packed.astype(np.uint32)
    t = (packed & 0xFFFF).astype(np.uint16).view(np.int16).astype(np.float32) / np.float32(32767.0)
    w = (packed >> 16).astype(np.float32) * np.float32(max_weight / 65535.0)
    return t, w


def pack_colors(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 RGB -> (...) uint32 RGBA8 with alpha 255."""
    rgb = rgb.astype(np.uint32)
    return (rgb[..., 0] | (rgb[..., 1] << 8) | (rgb[..., 2] << 16) | np.uint32(0xFF000000)).astype(np.uint32)


def unpack_colors(packed: np.ndarray) -> np.ndarray:
    """(...) uint32 RGBA8 -> (..., 3) uint8 RGB."""
    packed = packed.astype(np.uint32)
    return np.stack([(packed >> s) & 0xFF for s in (0, 8, 16)], axis=-1).astype(np.uint8)
