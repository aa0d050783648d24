"""TSDFVolume boundary validation, properties, reset and save/load."""
import numpy as np
import pytest

from vkfusion import Intrinsics, TSDFVolume

INTR = Intrinsics(8, 6, 6.0, 6.0, 3.5, 2.5)


@pytest.fixture
def vol(ctx):
    return TSDFVolume((6, 5, 4), 0.1, (-0.3, -0.25, 0.5), truncation_m=0.2, max_weight=10.0, color=True)


def test_properties_and_int_resolution(ctx, vol):
    assert vol.resolution == (6, 5, 4) and vol.voxel_size_m == pytest.approx(0.1)
    assert vol.origin_m == pytest.approx((-0.3, -0.25, 0.5)) and vol.truncation_m == pytest.approx(0.2)
    assert vol.max_weight == 10.0 and vol.has_color and vol.grid.voxel_count == 120
    assert vol.native.grid.voxel_count == 120
    assert TSDFVolume(3, 0.1, truncation_m=0.3).resolution == (3, 3, 3)


@pytest.mark.parametrize("kwargs,match", [
    (dict(resolution=(0, 2, 2)), "resolution"), (dict(resolution=(2, 2)), "resolution"),
    (dict(voxel_size_m=0.0), "voxel_size_m"), (dict(truncation_m=-1.0), "truncation_m"),
    (dict(max_weight=float("nan")), "max_weight"), (dict(origin_m=(0, 0)), "origin_m"),
])
def test_constructor_rejects(ctx, kwargs, match):
    args = dict(resolution=4, voxel_size_m=0.1, truncation_m=0.3) | kwargs
    with pytest.raises(ValueError, match=match):
        TSDFVolume(**args)


@pytest.mark.parametrize("depth,match", [
    (np.ones((6, 8), np.float64), "depth_m"), (np.ones((5, 8), np.float32), "depth_m"),
    (np.full((6, 8), np.nan, np.float32), "depth_m"), (-np.ones((6, 8), np.float32), "depth_m"),
])
def test_integrate_rejects_depth(vol, depth, match):
    with pytest.raises(ValueError, match=match):
        vol.integrate(depth, INTR, np.eye(4))


def test_integrate_rejects_pose_colour_weighting(vol):
    depth = np.ones((6, 8), np.float32)
    bad_pose = np.eye(4)
    bad_pose[0, 0] = 2.0
    with pytest.raises(ValueError, match="T_world_cam"):
        vol.integrate(depth, INTR, bad_pose)
    with pytest.raises(ValueError, match="color"):
        vol.integrate(depth, INTR, np.eye(4), color=np.zeros((6, 8, 3), np.float32))
    with pytest.raises(ValueError, match="color"):
        vol.integrate(depth, INTR, np.eye(4), color=np.zeros((6, 7, 3), np.uint8))
    with pytest.raises(ValueError, match="weighting"):
        vol.integrate(depth, INTR, np.eye(4), weighting="linear")
    with pytest.raises(ValueError, match="intrinsics"):
        vol.integrate(depth, (6.0, 6.0, 3.5, 2.5), np.eye(4))


def test_raycast_and_render_reject(vol):
    with pytest.raises(ValueError, match="T_world_cam"):
        vol.raycast(INTR, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="min_depth_m"):
        vol.raycast(INTR, np.eye(4), min_depth_m=2.0, max_depth_m=1.0)
    with pytest.raises(ValueError, match="target_m"):
        vol.render((0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="up"):
        vol.render((0, 0, 0), (0, 1, 0), up=(0, 2, 0))
    with pytest.raises(ValueError, match="near_m"):
        vol.render((0, 0, 0), (0, 0, 1), near_m=2.0, far_m=1.0)
    with pytest.raises(ValueError, match="mode"):
        vol.render((0, 0, 0), (0, 0, 1), mode="wire")
    with pytest.raises(ValueError, match="color"):
        TSDFVolume(2, 0.1, truncation_m=0.2).render((0, 0, 0), (0, 0, 1), mode="color")
    with pytest.raises(ValueError, match="width"):
        vol.render((0, 0, 0), (0, 0, 1), width=0)


def test_reset_and_save_load_round_trip(vol, tmp_path):
    depth = np.full((6, 8), 0.8, np.float32)
    rgb = np.full((6, 8, 3), (10, 20, 30), np.uint8)
    vol.integrate(depth, INTR, np.eye(4), color=rgb)
    assert vol.weight().max() > 0 and (vol.color() == (10, 20, 30)).all(axis=-1).any()
    path = tmp_path / "vol.npz"
    vol.save(path)
    loaded = TSDFVolume.load(path)
    assert loaded.resolution == vol.resolution and loaded.origin_m == vol.origin_m
    assert loaded.voxel_size_m == vol.voxel_size_m and loaded.truncation_m == vol.truncation_m
    assert loaded.max_weight == vol.max_weight and loaded.has_color
    np.testing.assert_array_equal(loaded.grid.download_tsdf(), vol.grid.download_tsdf())
    np.testing.assert_array_equal(loaded.color(), vol.color())
    vol.reset()
    assert np.all(vol.weight() == 0) and np.all(vol.tsdf() == 1) and np.all(vol.color() == 0)
    np.savez(tmp_path / "other.npz", a=1)
    with pytest.raises(ValueError, match="not a saved vkfusion map: no "):
        TSDFVolume.load(tmp_path / "other.npz")
