import pytest

from vkfusion.config import FusionConfig


def test_defaults_are_valid_and_derived_values():
    c = FusionConfig()
    assert c.volume_resolution == (256, 256, 256)
    assert c.voxel_size_m == pytest.approx(3.0 / 256)
    assert c.effective_truncation_m == pytest.approx(4 * 3.0 / 256)
    assert c.origin_m() == (-1.5, -1.5, 0.0)
    assert c.icp_iterations == (10, 5, 4)
    assert c.prediction_level is None
    assert [c.effective_prediction_level(w) for w in (1200, 640, 639, 320, 200, 1)] == [2, 2, 1, 1, 0, 0]
    assert FusionConfig(pyramid_levels=2, icp_iterations=(10, 5)).effective_prediction_level(640) == 1
    assert c.with_(prediction_level=0).effective_prediction_level(640) == 0


def test_scalars_expand_to_triples():
    c = FusionConfig(volume_resolution=128, volume_size_m=2.56)
    assert c.volume_resolution == (128, 128, 128) and c.voxel_size_m == pytest.approx(0.02)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"volume_resolution": (1, 8, 8), "volume_size_m": (0.1, 0.8, 0.8)}, "volume_resolution"),
        ({"volume_resolution": 600, "volume_size_m": 6.0}, "exceeds 512"),
        ({"volume_size_m": (3.0, 2.0, 3.0)}, "cubic"),
        ({"volume_size_m": -1.0}, "positive"),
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
        ({"volume_resolution": (2, 2)}, "three"),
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
