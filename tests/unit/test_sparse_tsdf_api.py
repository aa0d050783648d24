"""SparseTSDFVolume boundary validation, properties, regions, reset, memory and save/load."""
import numpy as np
import pytest

from vkfusion import Intrinsics, SparseTSDFVolume
from vkfusion.config import default_truncation_m
from vkfusion.maps import load_map

INTR = Intrinsics(16, 12, 12.0, 12.0, 7.5, 5.5)


def _fused(color=True, voxel=0.05):
    vol = SparseTSDFVolume(voxel, color=color, max_weight=10.0)
    depth = np.full((12, 16), 1.0, np.float32)
    depth[:, 8:] = 1.3
    rgb = np.zeros((12, 16, 3), np.uint8)
    rgb[..., 0] = 200
    vol.integrate(depth, INTR, np.eye(4), color=rgb if color else None)
    return vol


def test_properties_and_defaults(ctx):
    vol = SparseTSDFVolume(0.01)
    assert vol.voxel_size_m == 0.01 and vol.truncation_m == pytest.approx(default_truncation_m(0.01))
    assert vol.max_weight == 128.0 and not vol.has_color and vol.allocated_blocks == 0 and vol.bounds_m() is None
    assert vol.block_capacity == 4 * vol.page_blocks and vol.memory_bytes > 0 and not vol.map_full
    assert SparseTSDFVolume(0.01, block_capacity=100).block_capacity == 100
    summary = _fused().summary()
    assert summary["map"] == "sparse" and summary["voxel_size_m"] == 0.05
    assert summary["allocated_blocks"] > 0 and summary["map_memory_bytes"] > 0


@pytest.mark.parametrize("kwargs,match", [
    (dict(voxel_size_m=0.0), "voxel_size_m"), (dict(voxel_size_m=float("inf")), "voxel_size_m"),
    (dict(truncation_m=-1.0), "truncation_m"), (dict(max_weight=float("nan")), "max_weight"),
    (dict(block_capacity=0), "block_capacity"), (dict(block_capacity=2.5), "block_capacity"),
    (dict(initial_blocks=0), "initial_blocks"), (dict(max_deferred_requests=0), "max_deferred_requests"),
])
def test_constructor_rejects(ctx, kwargs, match):
    with pytest.raises(ValueError, match=match):
        SparseTSDFVolume(**({"voxel_size_m": 0.01} | kwargs))


def test_integrate_and_regions_reject_bad_input(ctx):
    vol = _fused()
    with pytest.raises(ValueError, match="depth_m"):
        vol.integrate(np.ones((12, 15), np.float32), INTR, np.eye(4))
    with pytest.raises(ValueError, match="weighting"):
        vol.integrate(np.ones((12, 16), np.float32), INTR, np.eye(4), weighting="fancy")
    with pytest.raises(ValueError, match="shape"):
        vol.tsdf_region((0, 0, 0), (4, 0, 4))
    with pytest.raises(ValueError, match="origin_m"):
        vol.tsdf_region((0, 0), 4)
    with pytest.raises(ValueError, match="color=False"):
        SparseTSDFVolume(0.05).color_region((0, 0, 0), 2)


def test_regions_round_origin_to_the_voxel_grid(ctx):
    vol = _fused()
    lo, hi = vol.bounds_m()
    shape = tuple(int(n) for n in np.round((hi - lo) / 0.05))
    t, w = vol.tsdf_region(lo, shape), vol.weight_region(lo, shape)
    assert (w > 0).sum() > 50 and np.all(t[w == 0] == 1.0) and (t[w > 0] < 0).any() and (t[w > 0] > 0).any()
    np.testing.assert_array_equal(vol.tsdf_region(lo + 0.02, shape), t)  # rounded to the same corner
    shifted = vol.tsdf_region(lo + np.array([0.05, 0.0, 0.0]), shape)
    np.testing.assert_array_equal(shifted[:-1, :, :], t[1:, :, :])  # one voxel along x
    c = vol.color_region(lo, shape)
    assert np.all(c[w == 0] == 0) and (c[..., 0] == 200).sum() > 50  # colour in the band only
    assert set(np.unique(c[..., 0])) <= {0, 200} and np.all(c[..., 1:] == 0)
    far = vol.tsdf_region((1000.0, -1000.0, 50.0), 3)
    assert np.all(far == 1.0)  # nothing is known far away


def test_save_load_round_trip(ctx, tmp_path):
    vol = _fused()
    vol.save(tmp_path / "map.npz")
    loaded = load_map(tmp_path / "map.npz")
    assert isinstance(loaded, SparseTSDFVolume) and loaded.has_color and loaded.max_weight == 10.0
    assert loaded.voxel_size_m == vol.voxel_size_m and loaded.truncation_m == pytest.approx(vol.truncation_m)
    lo, hi = vol.bounds_m()
    shape = tuple(int(n) for n in np.round((hi - lo) / 0.05))
    for region in ("tsdf_region", "weight_region", "color_region"):
        np.testing.assert_array_equal(getattr(loaded, region)(lo, shape), getattr(vol, region)(lo, shape))
    assert len(loaded.extract_mesh().faces) == len(vol.extract_mesh().faces) > 0
    with pytest.raises(ValueError, match="not a saved vkfusion map"):
        np.savez(tmp_path / "other.npz", x=1)
        SparseTSDFVolume.load(tmp_path / "other.npz")


def test_reset_forgets_and_shrinks(ctx):
    vol = SparseTSDFVolume(0.01, initial_blocks=64)
    small = vol.memory_bytes
    depth = np.full((12, 16), 0.8, np.float32)
    vol.integrate(depth, Intrinsics(16, 12, 4.0, 4.0, 7.5, 5.5), np.eye(4))  # a wide view: many blocks
    assert vol.allocated_blocks > 64 and vol.memory_bytes > small
    vol.reset()
    assert vol.allocated_blocks == 0 and vol.memory_bytes == small and vol.bounds_m() is None
    assert len(vol.extract_mesh().vertices) == 0
