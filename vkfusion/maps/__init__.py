"""The two maps behind one interface (`TSDFMap`): the dense `TSDFVolume` and the sparse
`SparseTSDFVolume`; `make_map(config)` builds the one a FusionConfig asks for."""
from __future__ import annotations

from .base import TSDFMap
from .sparse_tsdf_volume import SparseTSDFVolume
from .tsdf_volume import TSDFVolume

__all__ = ["TSDFMap", "TSDFVolume", "SparseTSDFVolume", "make_map", "load_map"]


def make_map(config, device=None) -> TSDFMap:
    """The map of a FusionConfig (config.map): its voxel size, truncation, weight cap, colour and,
    for the dense map, its box."""
    c = config
    if c.map == "dense":
        return TSDFVolume(c.volume_resolution, c.voxel_size_m, c.origin_m(), c.effective_truncation_m, c.max_weight,
                          color=c.color, device=device)
    return SparseTSDFVolume(c.voxel_size_m, c.effective_truncation_m, c.max_weight, color=c.color, device=device)


def load_map(path, device=None) -> TSDFMap:
    """A map written by TSDFVolume.save or SparseTSDFVolume.save."""
    import numpy as np

    with np.load(path) as f:
        kind = str(f["map"]) if "map" in f.files else "dense"
    return (SparseTSDFVolume if kind == "sparse" else TSDFVolume).load(path, device=device)
