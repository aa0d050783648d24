"""One source of truth: stage wrappers take their defaults from FusionConfig, bindings have none,
and every layer orders depth limits (min, max)."""
from __future__ import annotations

import inspect

import numpy as np
import pytest

from vkfusion import _native
from vkfusion.config import FusionConfig
from vkfusion.icp import ICP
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
    assert d["max_condition_number"] == c.health.max_condition_number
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
