"""Kinect-like noise: axial statistics, quantisation, dropout, missing pixels, range, seeding."""
import dataclasses

import numpy as np
import pytest

from vkfusion.camera import Intrinsics
from vkfusion.synthetic import NoiseModel, RoomScene, look_at, render

K = Intrinsics(320, 240, 262.5, 262.5, 159.5, 119.5)
OFF = NoiseModel(axial=False, angle_term=False, lateral=False, quantize=False, grazing_dropout=False,
                 missing_fraction=0.0, depth_min_m=0.0, depth_max_m=100.0)


@pytest.fixture(scope="module")
def scene():
    return RoomScene()


def wall_view(scene, distance_m):
    """Camera at 1.3 m height facing the +x wall (x = 2) from `distance_m`."""
    return render(scene, K, look_at([2.0 - distance_m, 0.0, 1.3], [2.0, 0.0, 1.3]))


@pytest.mark.parametrize("distance_m", [1.0, 3.0])
def test_axial_std_matches_model_on_flat_wall(scene, distance_m):
    view = wall_view(scene, distance_m)
    model = dataclasses.replace(OFF, axial=True, angle_term=True)
    noisy = model.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(3))
    patch = (slice(70, 170), slice(110, 210))
    residual = (noisy - view.depth_m)[patch]
    assert np.all(view.label[patch] == 0)
    sigma = model.sigma_axial_m(distance_m)
    assert abs(residual.std() / sigma - 1.0) < 0.2
    assert abs(residual.mean()) < 3 * sigma / np.sqrt(residual.size)
    theta = np.arccos(view.cos_incidence[patch])
    normalised = residual / model.sigma_axial_m(view.depth_m[patch], theta)
    assert abs(normalised.std() - 1.0) < 0.05


def test_sigma_model_values():
    model = NoiseModel()
    assert model.sigma_axial_m(0.4) == pytest.approx(0.0012)
    assert model.sigma_axial_m(3.0) == pytest.approx(0.0012 + 0.0019 * 2.6**2)
    assert model.sigma_axial_m(1.0, np.deg2rad(60)) > model.sigma_axial_m(1.0, 0.0)
    no_angle = NoiseModel(angle_term=False)
    assert no_angle.sigma_axial_m(1.0, np.deg2rad(60)) == pytest.approx(no_angle.sigma_axial_m(1.0))
    assert np.isfinite(model.sigma_axial_m(1.0, np.pi / 2))
    assert model.sigma_lateral_px(0.0, 640) == pytest.approx(0.8)
    assert model.sigma_lateral_px(0.0, 160) == pytest.approx(0.2)


def test_quantisation_lands_on_disparity_levels(scene):
    view = wall_view(scene, 2.5)
    model = dataclasses.replace(OFF, axial=True, quantize=True)
    z = model.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(0)).astype(np.float64)
    bf = 0.075 * model.disparity_focal_px(K)
    assert model.disparity_focal_px(K) == pytest.approx(525.0)
    units = 8 * bf / z[z > 0]
    np.testing.assert_allclose(units, np.round(units), atol=1e-3)
    step_m = 2.5**2 / (8 * bf)
    assert len(np.unique(np.round(units))) < 8 * model.sigma_axial_m(2.5) / step_m + 10
    clean = model.quantize_depth(view.depth_m, K)
    assert np.abs(clean - view.depth_m).max() <= step_m


def test_grazing_dropout(scene):
    view = render(scene, K, look_at([1.5, -1.2, 0.45], [-2.0, 1.2, 0.3]))
    model = dataclasses.replace(OFF, grazing_dropout=True)
    z = model.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(1))
    theta_deg = np.degrees(np.arccos(view.cos_incidence))
    grazing = theta_deg > 80.0
    assert grazing.sum() > 500
    assert np.mean(z[grazing] == 0.0) > 0.8
    assert np.all(z[theta_deg < 75.0] > 0.0)
    off = OFF.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(1))
    assert np.all(off > 0.0)


def test_missing_fraction_and_range(scene):
    view = render(scene, K, look_at([-1.6, -1.2, 1.3], [2.0, 1.5, 0.5]))
    model = dataclasses.replace(OFF, missing_fraction=0.05)
    z = model.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(2))
    assert abs(np.mean(z == 0.0) - 0.05) < 0.01
    ranged = dataclasses.replace(OFF, depth_min_m=1.0, depth_max_m=3.0)
    z = ranged.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(2))
    inside = (view.depth_m >= 1.0) & (view.depth_m <= 3.0)
    assert (~inside).sum() > 1000 and inside.sum() > 1000
    np.testing.assert_array_equal(z > 0.0, inside)
    assert z.dtype == np.float32


def test_default_model_is_realistic(scene):
    view = wall_view(scene, 1.5)
    z = NoiseModel().apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(4))
    valid = z > 0
    assert 0.95 < valid.mean() < 0.999
    assert np.abs(z[valid] - view.depth_m[valid]).std() < 0.02


def test_seeding_and_independent_streams(scene):
    view = wall_view(scene, 2.0)
    model = NoiseModel()
    a = model.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(7))
    b = model.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(7))
    c = model.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    axial = dataclasses.replace(OFF, axial=True)
    with_missing = dataclasses.replace(axial, missing_fraction=0.1)
    x = axial.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(9))
    y = with_missing.apply(view.depth_m, view.cos_incidence, K, np.random.default_rng(9))
    kept = y > 0
    np.testing.assert_array_equal(x[kept], y[kept])


def test_invalid_input_stays_invalid():
    depth = np.full((240, 320), 2.0)
    depth[:10] = 0.0
    depth[10:20] = np.nan
    z = NoiseModel(lateral=False).apply(depth, np.ones_like(depth), K, np.random.default_rng(0))
    assert np.all(z[:20] == 0.0)
    with pytest.raises(ValueError):
        NoiseModel().apply(np.ones((10, 10)), np.ones((10, 10)), K, np.random.default_rng(0))


@pytest.mark.parametrize("kwargs", [dict(missing_fraction=1.5), dict(depth_min_m=5.0, depth_max_m=4.0),
                                    dict(grazing_drop_prob=-0.1), dict(baseline_m=0.0), dict(max_angle_deg=90.0)])
def test_invalid_parameters_are_rejected(kwargs):
    with pytest.raises(ValueError):
        NoiseModel(**kwargs)
