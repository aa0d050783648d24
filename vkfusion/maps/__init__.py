"""The two maps behind one interface (`TSDFMap`): the dense `TSDFVolume` and the sparse
`SparseTSDFVolume`; `make_map(config)` builds the one a FusionConfig asks for."""
from __future__ import annotations

from .base import TSDFMap
from .sparse_tsdf_volume import SparseTSDFVolume
from .tsdf_volume import TSDFVolume

__all__ = ["TSDFMap", "TSDFVolume", "SparseTSDFVolume", "make_map", "map_budget_mb", "load_map"]


def make_map(config, device=None) -> TSDFMap:
    """The map of a FusionConfig (config.map): its voxel size, truncation, weight cap, colour and,
    for the dense map, its box; for the sparse map its device budget (`map_budget_mb`)."""
    c = config
    if c.map == "dense":
        return TSDFVolume(c.volume_resolution, c.voxel_size_m, c.origin_m(), c.effective_truncation_m, c.max_weight,
                          color=c.color, device=device)
    return SparseTSDFVolume(c.voxel_size_m, c.effective_truncation_m, c.max_weight, color=c.color, device=device,
                            device_budget_bytes=int(map_budget_mb(c, device) * 2**20))


def map_budget_mb(config, device=None) -> float:
    """The sparse map's device memory budget in MiB: config.map_budget_mb, or when None
    vkfusion.config.default_map_budget_mb of the device's largest device-local heap."""
    from ..config import default_map_budget_mb
    from ..engine import default_context

    if config.map_budget_mb is not None:
        return float(config.map_budget_mb)
    heaps = default_context(device).selected.get("heaps", [])
    local = [h["size_bytes"] for h in heaps if h["device_local"]] or [h["size_bytes"] for h in heaps]
    return default_map_budget_mb(max(local))


def load_map(path, device=None) -> TSDFMap:
    """A map written by TSDFVolume.save or SparseTSDFVolume.save (DataError for anything else)."""
    from ..io.map_file import saved_map_kind

    return (SparseTSDFVolume if saved_map_kind(path) == "sparse" else TSDFVolume).load(path, device=device)
