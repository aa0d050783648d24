"""Sparse TSDF integration (shaders/sparse_tsdf_integrate.comp with the block allocation) against
the numpy reference: the dense rule applied to the blocks each frame lists, at awkward image
sizes, over several frames, with colour and cos-depth weights; and the same voxels as the dense
map over the same region."""
import numpy as np
import pytest

from vkfusion import Intrinsics, SparseTSDFVolume, TSDFVolume
from vkfusion.reference import sparse_tsdf as ref

VOXEL = 0.02
MAX_WEIGHT = 16.0
TSDF_TOL = 2 / 32767 + 1e-6  # snorm16 quantisation of the stored result + float32 arithmetic
WEIGHT_TOL = MAX_WEIGHT / 65535 + 1e-6  # one unorm16 step


def _frame(width, height, seed):
    rng = np.random.default_rng(seed)
    focal = 0.9 * max(width, height) if max(width, height) > 1 else 1.0
    intr = Intrinsics(width, height, focal, focal * 0.95, (width - 1) / 2 + 0.25, (height - 1) / 2 - 0.15)
    T = np.eye(4)
    angle = rng.uniform(-0.3, 0.3)
    T[:3, :3] = [[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]]
    T[:3, 3] = rng.normal(size=3) * 0.1
    depth = rng.uniform(0.6, 1.6, (height, width)).astype(np.float32)
    if width * height > 1:
        depth[rng.random((height, width)) < 0.1] = 0.0
    return intr, depth, T, rng


def _gpu_blocks(vol):
    return ref.from_arrays(vol.block_keys(), np.asarray(vol.native.map.download_tsdf()), vol.max_weight)


def _compare(vol, blocks, ambiguous):
    gpu = _gpu_blocks(vol)
    assert set(gpu) >= {b for b, a in ambiguous.items() if not a.all()}  # every surely visible block allocated
    for b, (t, w) in blocks.items():
        if b not in gpu:
            assert ambiguous[b].all() or np.all(w == 0), b
            continue
        ok = ~ambiguous[b]
        np.testing.assert_allclose(gpu[b][0][ok], t[ok], atol=TSDF_TOL, rtol=0)
        np.testing.assert_allclose(gpu[b][1][ok], w[ok], atol=WEIGHT_TOL, rtol=0)


@pytest.mark.parametrize("size", [(1, 1), (5, 3), (17, 13), (40, 30)])
def test_integrate_matches_reference(ctx, size):
    intr, depth, T, rng = _frame(*size, seed=sum(size))
    vol = SparseTSDFVolume(VOXEL, truncation_m=0.06, max_weight=MAX_WEIGHT)
    blocks: dict = {}
    for frame in range(3):
        vol.integrate(depth, intr, T)
        blocks, ambiguous, _ = ref.integrate(blocks, depth, intr, T, VOXEL, 0.06, MAX_WEIGHT)
        _compare(vol, blocks, ambiguous)
        blocks = _gpu_blocks(vol)  # the next frame starts from the stored (quantised) values
        depth = (depth * rng.uniform(0.97, 1.03, depth.shape)).astype(np.float32)
    assert any((w > 0).any() for _, w in blocks.values())


def test_cos_depth_weighting_matches_reference(ctx):
    intr, _, T, _ = _frame(40, 30, seed=11)
    v, u = np.mgrid[0:30, 0:40]
    depth = (1.1 + 0.004 * u + 0.002 * v).astype(np.float32)  # a slanted plane
    depth[10:14, 15:22] = 0.0
    vol = SparseTSDFVolume(VOXEL, truncation_m=0.06, max_weight=MAX_WEIGHT)
    vol.integrate(depth, intr, T, weighting="cos_depth")
    blocks, ambiguous, _ = ref.integrate({}, depth, intr, T, VOXEL, 0.06, MAX_WEIGHT, "cos_depth")
    _compare(vol, blocks, ambiguous)
    weights = np.concatenate([w[w > 0] for _, w in _gpu_blocks(vol).values()])
    assert weights.size > 500 and weights.max() < 0.95  # cos θ < 1 and depth > 1 m shrink every weight


def test_all_invalid_depth_changes_nothing(ctx):
    intr, depth, T, _ = _frame(17, 13, seed=3)
    vol = SparseTSDFVolume(VOXEL)
    vol.integrate(depth, intr, T)
    before = np.asarray(vol.native.map.download_tsdf()).copy()
    vol.integrate(np.zeros_like(depth), intr, T)
    np.testing.assert_array_equal(np.asarray(vol.native.map.download_tsdf()), before)


def test_same_voxels_as_the_dense_map(ctx):
    """A dense box aligned with the block grid holds the voxels the sparse map holds (both use
    tsdf_update.glsl and the brick-marking rule); only rounding-ambiguous voxels may differ."""
    intr, depth, T, rng = _frame(64, 48, seed=5)
    sparse = SparseTSDFVolume(VOXEL, truncation_m=0.06, color=True)
    origin = (-64 * VOXEL, -64 * VOXEL, -64 * VOXEL)  # a corner of the block grid
    dense = TSDFVolume(128, VOXEL, origin, 0.06, color=True)
    color = rng.integers(0, 256, (48, 64, 3)).astype(np.uint8)
    for vol in (sparse, dense):
        vol.integrate(depth, intr, T, color=color)
        vol.integrate(depth * np.float32(1.01), intr, T, color=color[::-1].copy())
    t_s, w_s = sparse.tsdf_region(origin, 128), sparse.weight_region(origin, 128)
    t_d, w_d = dense.tsdf(), dense.weight()
    assert (w_d > 0).sum() > 20000
    same = np.isclose(t_s, t_d, atol=TSDF_TOL) & np.isclose(w_s, w_d, atol=WEIGHT_TOL)
    assert same.mean() > 0.9999, same.mean()  # rounding at pixel boundaries: a handful of voxels
    c_s, c_d = sparse.color_region(origin, 128), dense.color()
    assert np.mean(np.all(c_s == c_d, axis=-1)) > 0.9999


def test_a_pool_of_several_pages(ctx):
    """More than 65536 blocks: the pool spans two pages (two 128 MiB buffers); blocks of the second
    page integrate and raycast as those of the first, and equal an aligned dense box."""
    W, H = 520, 400
    intr = Intrinsics(W, H, 200.0, 200.0, (W - 1) / 2, (H - 1) / 2)
    depth = np.full((H, W), 1.2, np.float32)
    depth[:, W // 2:] = 1.5  # two planes, a step between them
    vol = SparseTSDFVolume(0.002, truncation_m=0.01, page_blocks=65536)  # 128 MiB: fits any device
    vol.integrate(depth, intr, np.eye(4))
    keys = vol.block_keys()
    assert len(keys) > 65536 and vol.native.map.page_count == 2
    # a block of the second page, the box around it: the one farthest inside the image (allocation
    # order, and so which blocks land on the second page, varies from run to run)
    second = keys[65536:]
    centre = (second + 0.5) * 8 * 0.002
    u = 200.0 * centre[:, 0] / centre[:, 2] + (W - 1) / 2
    v = 200.0 * centre[:, 1] / centre[:, 2] + (H - 1) / 2
    block = second[np.argmax(np.minimum.reduce([u, W - 1 - u, v, H - 1 - v]))]
    corner = ((block - 4) * 8) * 0.002
    dense = TSDFVolume((64, 64, 64), 0.002, tuple(corner), 0.01)
    dense.integrate(depth, intr, np.eye(4))
    t_s, w_s = vol.tsdf_region(corner, 64), vol.weight_region(corner, 64)
    assert (dense.weight() > 0).sum() > 10000
    same = np.isclose(t_s, dense.tsdf(), atol=TSDF_TOL) & np.isclose(w_s, dense.weight(), atol=WEIGHT_TOL)
    assert same.mean() > 0.9999, same.mean()  # rounding at pixel boundaries, as above
    _, _, predicted = vol.raycast(intr, np.eye(4), depth_hint_m=depth, hint_window_m=0.015)
    inner = predicted[2:-2, 2:W // 2 - 3]
    assert np.all(inner > 0) and np.abs(inner - 1.2).max() < 1e-3
