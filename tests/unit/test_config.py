import pytest

from vkfusion.config import DEFAULT_VOXEL_SIZE_M, FusionConfig, default_truncation_m


def test_defaults_are_valid_and_derived_values():
    c = FusionConfig()
    assert c.map == "sparse" and c.voxel_size_m == DEFAULT_VOXEL_SIZE_M
    assert c.volume_resolution is None and c.volume_size_m is None
    assert c.effective_truncation_m == pytest.approx(max(4 * DEFAULT_VOXEL_SIZE_M, 0.025))
    assert c.icp_iterations == (0, 15, 4)
    assert c.prediction_level is None
    assert [c.effective_prediction_level(w) for w in (1200, 640, 639, 320, 200, 1)] == [2, 2, 1, 1, 0, 0]
    assert FusionConfig(pyramid_levels=2, icp_iterations=(10, 5)).effective_prediction_level(640) == 1
    assert c.with_(prediction_level=0).effective_prediction_level(640) == 0
    with pytest.raises(ValueError, match="dense box"):
        c.origin_m()


def test_dense_defaults_and_placement():
    c = FusionConfig(map="dense")
    assert c.volume_resolution == (384, 384, 384) and c.voxel_size_m == pytest.approx(4.0 / 384)
    assert c.effective_truncation_m == pytest.approx(4 * 4.0 / 384)
    assert c.origin_m() == (-2.0, -2.0, 0.0)


def test_dense_box_from_any_of_resolution_size_voxel():
    assert FusionConfig(map="dense", volume_resolution=128, volume_size_m=2.56).voxel_size_m == pytest.approx(0.02)
    c = FusionConfig(map="dense", voxel_size_m=0.01)
    assert c.volume_resolution == (384,) * 3 and c.volume_size_m == pytest.approx((3.84,) * 3)
    c = FusionConfig(map="dense", volume_size_m=(4.0, 3.0, 4.0), voxel_size_m=0.02)
    assert c.volume_resolution == (200, 150, 200)
    assert FusionConfig(map="dense", volume_size_m=7.68).voxel_size_m == pytest.approx(0.02)


def test_with_re_resolves_from_what_was_given():
    dense = FusionConfig(map="dense", volume_resolution=128)
    assert dense.with_(volume_size_m=2.56).voxel_size_m == pytest.approx(0.02)  # not a three-way conflict
    assert FusionConfig(voxel_size_m=0.005).with_(max_weight=64.0).voxel_size_m == 0.005


def test_default_truncation_is_four_voxels_and_at_least_2_5_cm():
    assert default_truncation_m(0.01) == pytest.approx(0.04) and default_truncation_m(0.004) == pytest.approx(0.025)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"map": "dense", "volume_resolution": (1, 8, 8), "volume_size_m": (0.1, 0.8, 0.8)}, "volume_resolution"),
        ({"map": "dense", "volume_resolution": 600, "volume_size_m": 6.0}, "exceeds 512"),
        ({"map": "dense", "volume_size_m": (3.0, 2.0, 3.0)}, "cubic"),
        ({"map": "dense", "volume_size_m": -1.0}, "positive"),
        ({"map": "dense", "volume_resolution": 64, "volume_size_m": 2.0, "voxel_size_m": 0.5}, "disagree"),
        ({"volume_resolution": 128}, "apply to map='dense' only"),
        ({"volume_origin_m": (0, 0, 0)}, "apply to map='dense' only"),
        ({"map": "octree"}, "map must be one of"),
        ({"voxel_size_m": 0.0}, "voxel_size_m"),
        ({"truncation_m": 0.0}, "truncation_m"),
        ({"weighting": "fancy"}, "weighting"),
        ({"depth_min_m": 5.0}, "depth_min_m"),
        ({"icp_iterations": (10, 5)}, "icp_iterations"),
        ({"tracking": "magic"}, "tracking"),
        ({"icp_angle_threshold_deg": 95.0}, "angle"),
        ({"icp_min_translation_m": 0.0}, "icp_min_rotation_rad and icp_min_translation_m"),
        ({"prediction_level": 3}, "prediction_level"),
        ({"prediction_level": 1.0}, "prediction_level"),
        ({"bilateral_radius_px": 16}, "bilateral_radius_px"),
        ({"map": "dense", "volume_resolution": (2, 2)}, "three"),
    ],
)
def test_invalid_values_are_rejected(changes, message):
    with pytest.raises(ValueError, match=message):
        FusionConfig(**changes)


def test_frozen_and_with():
    c = FusionConfig()
    with pytest.raises(AttributeError):
        c.max_weight = 3.0  # type: ignore[misc]
    assert c.with_(max_weight=64.0).max_weight == 64.0
    with pytest.raises(ValueError):
        c.with_(max_weight=-1.0)
