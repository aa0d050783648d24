"""One source of truth: stage wrappers take their defaults from FusionConfig, bindings have none,
and every layer orders depth limits (min, max)."""
from __future__ import annotations

import inspect

import numpy as np
import pytest

from vkfusion import SparseTSDFVolume, TSDFVolume, _native
from vkfusion.config import DEFAULT_INITIAL_BLOCKS, FusionConfig, default_truncation_m
from vkfusion.icp import ICP
from vkfusion.maps import make_map
from vkfusion.surface_measurement import SurfaceMeasurement


def _defaults(fn) -> dict:
    return {k: p.default for k, p in inspect.signature(fn).parameters.items() if p.default is not p.empty}


def test_icp_defaults_are_fusion_config_defaults():
    c = FusionConfig()
    d = _defaults(ICP.__init__)
    assert d["levels"] == c.pyramid_levels and tuple(d["iterations"]) == c.icp_iterations
    assert d["distance_threshold_m"] == c.icp_distance_threshold_m
    assert d["angle_threshold_deg"] == c.icp_angle_threshold_deg
    assert d["min_rotation_rad"] == c.icp_min_rotation_rad and d["min_translation_m"] == c.icp_min_translation_m
    assert d["degeneracy_ratio"] == c.icp_degeneracy_ratio and d["weak_ratio"] == c.icp_weak_ratio
    assert d["downsample_max_spread_m"] == c.icp_downsample_max_spread_m
    assert d["noise_weights"] == c.icp_noise_weights


def test_surface_measurement_defaults_are_fusion_config_defaults():
    c = FusionConfig()
    d = _defaults(SurfaceMeasurement.__init__)
    assert (d["levels"], d["sigma_space_px"], d["sigma_depth_m"], d["radius_px"]) == \
        (c.pyramid_levels, c.bilateral_sigma_space_px, c.bilateral_sigma_depth_m, c.bilateral_radius_px)


def test_bindings_have_no_defaults_of_their_own(ctx):
    with pytest.raises(TypeError):
        _native.SurfaceMeasurement(ctx, 8, 8, 1)  # sigmas and radius must come from the caller
    with pytest.raises(TypeError):
        _native.Icp(ctx, 8, 8, 1)  # use_subgroups, noise_weights, model_level too
    for doc in (_native.Icp.record_model_pyramid.__doc__, _native.SurfaceMeasurement.__init__.__doc__,
                _native.Icp.__init__.__doc__):
        assert " = " not in doc.splitlines()[0], doc


def test_map_defaults_are_fusion_config_defaults(ctx):
    c = FusionConfig()
    for cls in (SparseTSDFVolume, TSDFVolume):
        d = _defaults(cls.__init__)
        assert d["max_weight"] == c.max_weight and d["truncation_m"] is None  # None: default_truncation_m
    sparse = SparseTSDFVolume(0.01)
    assert sparse.native.map.capacity == DEFAULT_INITIAL_BLOCKS and sparse.native.desc.initial_blocks == DEFAULT_INITIAL_BLOCKS
    assert sparse.truncation_m == pytest.approx(default_truncation_m(0.01)) and sparse.max_weight == c.max_weight
    for config in (c.with_(max_weight=7.0, truncation_m=0.05), c.with_(map="dense", volume_resolution=16)):
        volume = make_map(config, ctx)
        assert volume.max_weight == config.max_weight
        assert volume.truncation_m == pytest.approx(config.effective_truncation_m)
        assert volume.voxel_size_m == pytest.approx(config.voxel_size_m)


def test_native_descriptors_have_no_defaults_of_their_own(ctx):
    """Every tunable of a native descriptor is 0 until the caller sets it, and 0 is refused: a value
    the Python side forgot cannot silently fall back to a second copy of a default."""
    sparse, grid, cam = _native.SparseDesc(), _native.GridDesc(), _native.LookAtCamera()
    assert (sparse.voxel_size_m, sparse.truncation_m, sparse.max_weight, sparse.initial_blocks) == (0, 0, 0, 0)
    assert tuple(grid.resolution) == (0, 0, 0) and (grid.voxel_size_m, grid.truncation_m, grid.max_weight) == (0, 0, 0)
    assert (cam.fov_y_deg, cam.near_m, cam.far_m) == (0, 0, 0) and tuple(cam.target_m) == tuple(cam.up) == (0, 0, 0)
    with pytest.raises(ValueError, match="voxel_size_m"):
        _native.SparseTsdfVolume(ctx, sparse)
    sparse.voxel_size_m, sparse.truncation_m, sparse.max_weight = 0.01, 0.04, 128.0
    with pytest.raises(ValueError, match="initial_blocks"):
        _native.SparseTsdfVolume(ctx, sparse)
    with pytest.raises(ValueError, match="resolution"):
        _native.TsdfVolume(ctx, grid)
    with pytest.raises(ValueError, match="fov_y_deg"):
        _native.look_at_pinhole(cam, 4, 4)


def test_stage_bindings_take_every_argument_from_the_caller():
    """No py::arg defaults on the stage bindings: the Python wrappers pass everything (weighting,
    depth limits, the hint, min_weight ... from FusionConfig or their own signature)."""
    methods = [_native.TsdfVolume.record_integrate, _native.TsdfVolume.record_raycast,
               _native.SparseTsdfVolume.record_integrate, _native.SparseTsdfVolume.record_raycast,
               _native.SparseTsdfVolume.gather, _native.SparseTsdfVolume.upload, _native.MarchingCubes.extract,
               _native.SparseMarchingCubes.extract, _native.SurfaceMeasurement.record]
    for method in methods:
        assert " = " not in method.__doc__.splitlines()[0], method.__doc__


def test_depth_limits_are_min_then_max_in_every_layer(ctx):
    for fn in (SurfaceMeasurement.upload_depth_raw, SurfaceMeasurement.measure_raw):
        names = list(inspect.signature(fn).parameters)
        assert names.index("depth_min_m") < names.index("depth_max_m"), fn
    native = _native.SurfaceMeasurement.upload_depth_raw.__doc__
    assert native.index("depth_min_m") < native.index("depth_max_m")
    from vkfusion.camera import Intrinsics

    sm = SurfaceMeasurement(Intrinsics(3, 1, 10.0, 10.0, 1.0, 0.0), levels=1, device=ctx)
    sm.measure_raw(np.array([[500, 1000, 3000]], np.uint16), 1000.0, 0.8, 2.0)
    assert np.count_nonzero(sm.raw_depth_m()) == 1  # only 1 m lies in [0.8, 2.0]
