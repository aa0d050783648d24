"""TSDFVolume: the dense map, a box of voxels fixed at construction (KinectFusion §3.3 / §3.4).

A dense grid of resolution (X, Y, Z); voxel (i, j, k) has its centre at
origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_size_m in world metres. Nothing outside the box is
mapped. Storage: vkfusion.voxel_grid / shaders/include/tsdf_voxel.glsl; values and rules as
vkfusion.maps.base says.
"""
from __future__ import annotations

from typing import Any, Optional, Sequence, Union

import numpy as np

from .. import _native
from ..checks import check_positive
from ..config import DEFAULT_MAX_WEIGHT, default_truncation_m
from ..errors import DataError
from ..io.files import atomic_output
from ..io.map_file import MAP_FORMAT_VERSION, read_map_file
from ..voxel_grid import EMPTY_VOXEL, to_grid, unpack_colors, unpack_voxels
from .base import PathLike, TSDFMap, check_resolution, vec3


class TSDFVolume(TSDFMap):
    """Dense TSDF volume on the GPU (optionally with per-voxel RGB).

    resolution: voxels per axis (one int or three); voxel_size_m: voxel edge in metres; origin_m:
    world corner of voxel (0, 0, 0); truncation_m: TSDF truncation (None: 4 voxels, at least
    2.5 cm, as FusionConfig); max_weight: cap of the running weights; color: keep an RGB colour per
    voxel; device: Vulkan device index, name substring or Context.
    """

    kind = "dense"

    def __init__(self, resolution: Union[int, Sequence[int]], voxel_size_m: float, origin_m=(0.0, 0.0, 0.0),
                 truncation_m: Optional[float] = None, max_weight: float = DEFAULT_MAX_WEIGHT, color: bool = False,
                 device=None):
        super().__init__(device)
        desc = _native.GridDesc()
        desc.resolution = check_resolution(resolution)
        desc.voxel_size_m = check_positive("voxel_size_m", voxel_size_m)
        desc.origin_m = vec3("origin_m", origin_m)
        desc.truncation_m = (default_truncation_m(desc.voxel_size_m) if truncation_m is None
                             else check_positive("truncation_m", truncation_m))
        desc.max_weight = check_positive("max_weight", max_weight)
        desc.color = bool(color)
        self._native = _native.TsdfVolume(self._ctx, desc)

    # -- properties -------------------------------------------------------------------------
    @property
    def resolution(self) -> tuple[int, int, int]:
        return tuple(self._native.desc.resolution)

    @property
    def voxel_size_m(self) -> float:
        return float(self._native.desc.voxel_size_m)

    @property
    def origin_m(self) -> tuple[float, float, float]:
        return tuple(self._native.desc.origin_m)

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
    def memory_bytes(self) -> int:
        n = int(np.prod(self.resolution))
        return n * 4 * (2 if self.has_color else 1)

    @property
    def native(self) -> "_native.TsdfVolume":
        """The native vkf::TsdfVolume (record_* methods for the pipeline)."""
        return self._native

    @property
    def grid(self) -> "_native.VoxelGrid":
        """The native VoxelGrid (consumed by marching cubes)."""
        return self._native.grid

    def bounds_m(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """The volume's box (lo, hi) in world metres."""
        lo = np.asarray(self.origin_m)
        return lo, lo + np.asarray(self.resolution) * self.voxel_size_m

    def summary(self) -> dict[str, Any]:
        lo, hi = self.bounds_m()
        return {"map": self.kind, "voxel_size_m": self.voxel_size_m, "map_memory_bytes": self.memory_bytes,
                "volume_resolution": list(self.resolution), "volume_origin_m": lo.tolist(),
                "volume_size_m": (hi - lo).tolist()}

    # -- the pipeline side ------------------------------------------------------------------
    def record_integrate(self, stream, depth_m, color, width, height, intrinsics, T_world_cam, weighting) -> None:
        self._native.record_integrate(stream, depth_m, color, width, height, intrinsics, T_world_cam, weighting)

    def record_raycast(self, stream, targets, intrinsics, T_world_cam, min_depth_m, max_depth_m, hint_depth_m=None,
                       hint_window_m=0.0) -> None:
        self._native.record_raycast(stream, targets, intrinsics, T_world_cam, min_depth_m, max_depth_m, hint_depth_m,
                                    hint_window_m)

    def record_render(self, stream, targets, camera, mode, light_dir, headlight) -> None:
        self._native.record_render(stream, targets, camera, mode, light_dir, headlight)

    def record_reset(self, stream) -> None:
        self._native.record_reset(stream)

    # -- host access ------------------------------------------------------------------------
    def _unpacked(self):
        t, w = unpack_voxels(self.grid.download_tsdf(), self.max_weight)
        return to_grid(t, self.resolution), to_grid(w, self.resolution)

    def tsdf(self) -> np.ndarray:
        """(X, Y, Z) float32 TSDF in [-1, 1] (+1 where never observed)."""
        return self._unpacked()[0]

    def weight(self) -> np.ndarray:
        """(X, Y, Z) float32 weights in [0, max_weight] (0 = never observed)."""
        return self._unpacked()[1]

    def color(self) -> np.ndarray:
        """(X, Y, Z, 3) uint8 RGB (0 where never coloured); ValueError without colour."""
        if not self.has_color:
            raise ValueError("this volume was created with color=False")
        return unpack_colors(to_grid(self.grid.download_color(), self.resolution))

    def color_weight(self) -> np.ndarray:
        """(X, Y, Z) float32 colour weights (alpha byte / 8, capped at min(max_weight, 31.875))."""
        if not self.has_color:
            raise ValueError("this volume was created with color=False")
        return to_grid((self.grid.download_color() >> 24).astype(np.float32) / 8.0, self.resolution)

    def _packed_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z) uint32 packed voxels of the region (EMPTY_VOXEL outside the volume)."""
        first, dims = self._region_origin(np.asarray(vec3("origin_m", origin_m)) - np.asarray(self.origin_m), shape)
        packed = to_grid(self.grid.download_tsdf(), self.resolution)
        out = np.full(dims, EMPTY_VOXEL, np.uint32)
        lo = np.maximum(first, 0)
        hi = np.minimum(first + np.asarray(dims), self.resolution)
        if np.all(hi > lo):
            out[tuple(slice(a - f, b - f) for a, b, f in zip(lo, hi, first))] = packed[tuple(slice(a, b) for a, b in zip(lo, hi))]
        return out

    def tsdf_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z) float32 TSDF of the voxels whose centres are origin + (i + 0.5) * voxel_size_m,
        origin = origin_m rounded to the nearest corner of the volume's grid; +1 outside the volume
        and where never observed."""
        return unpack_voxels(self._packed_region(origin_m, shape), self.max_weight)[0]

    def weight_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z) float32 weights of the voxels of `tsdf_region` (0 outside the volume)."""
        return unpack_voxels(self._packed_region(origin_m, shape), self.max_weight)[1]

    def save(self, path: PathLike) -> None:
        """Write an .npz with all metadata and the packed voxels (GPU linear order) to `path`
        exactly (no ".npz" appended), atomically."""
        arrays = dict(map=self.kind, resolution=np.array(self.resolution), voxel_size_m=self.voxel_size_m,
                      origin_m=np.array(self.origin_m), truncation_m=self.truncation_m,
                      max_weight=self.max_weight, color=self.has_color, tsdf_packed=self.grid.download_tsdf(),
                      format_version=MAP_FORMAT_VERSION)
        if self.has_color:
            arrays["color_packed"] = self.grid.download_color()
        with atomic_output(path) as tmp, open(tmp, "wb") as f:  # a file object: no ".npz" appended
            np.savez_compressed(f, **arrays)

    @classmethod
    def load(cls, path: PathLike, device=None) -> "TSDFVolume":
        """Volume written by save(); DataError naming the file and the field for anything a map
        file cannot hold (vkfusion.io.map_file)."""
        f = read_map_file(path)
        if "map" in f and str(f["map"]) != "dense":
            raise DataError(path, "holds a sparse map, not a dense one")
        vol = cls(tuple(int(n) for n in f["resolution"]), float(f["voxel_size_m"]),
                  tuple(float(x) for x in f["origin_m"]), float(f["truncation_m"]), float(f["max_weight"]),
                  bool(f["color"]), device)
        vol.grid.upload_tsdf(f["tsdf_packed"].astype(np.uint32))
        if vol.has_color:
            vol.grid.upload_color(f["color_packed"].astype(np.uint32))
        return vol

    def extract_mesh(self, min_weight: float = 0.0):
        """Triangle mesh of the zero level set (GPU marching cubes) as a trimesh.Trimesh; cells with
        a corner of weight <= min_weight (in [0, max_weight)) are left out."""
        from ..marching_cubes import extract_mesh

        return extract_mesh(self.grid, min_weight)
