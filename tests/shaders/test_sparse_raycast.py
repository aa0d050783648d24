"""Sparse raycast and render (shaders/sparse_raycast.comp, block_range.comp, render.comp) against
the numpy reference (the dense raycast over the blocks, skipping unallocated ones) and analytic
surfaces."""
import numpy as np
import pytest

from vkfusion import Intrinsics, SparseTSDFVolume
from vkfusion.reference import raycast as ref_raycast
from vkfusion.reference import sparse_tsdf as ref
from vkfusion.voxel_grid import pack_voxels

VOXEL = 0.02
TRUNC = 0.08
CENTRE = np.array([0.05, -0.03, 1.0])
RADIUS = 0.3


def sphere_map(color=False):
    """A sparse map uploaded from the analytic SDF of a sphere: the blocks holding a voxel with
    |sdf| <= truncation; weight 1 where sdf >= -truncation; colour from the position."""
    lo = np.floor((CENTRE - RADIUS - 2 * TRUNC) / (8 * VOXEL)).astype(int)
    hi = np.floor((CENTRE + RADIUS + 2 * TRUNC) / (8 * VOXEL)).astype(int)
    keys, packed, colors = [], [], []
    local = np.stack(np.meshgrid(*[np.arange(8)] * 3, indexing="ij"), -1)  # [x, y, z]
    for b in np.ndindex(*(hi - lo + 1)):
        b = np.array(b) + lo
        centres = (b * 8 + local + 0.5) * VOXEL
        sdf = np.linalg.norm(centres - CENTRE, axis=-1) - RADIUS
        if not (np.abs(sdf) <= TRUNC).any():
            continue
        tsdf = np.clip(sdf / TRUNC, -1, 1).astype(np.float32)
        weight = (sdf >= -TRUNC).astype(np.float32)
        keys.append(b)
        packed.append(pack_voxels(tsdf, weight, 64.0).transpose(2, 1, 0).ravel())
        rgb = np.clip((centres - CENTRE) / RADIUS * 127 + 128, 0, 255).astype(np.uint32)
        colors.append((rgb[..., 0] | (rgb[..., 1] << 8) | (rgb[..., 2] << 16) | (0xFF << 24)).transpose(2, 1, 0).ravel())
    vol = SparseTSDFVolume(VOXEL, TRUNC, max_weight=64.0, color=color)
    vol.native.upload(np.array(keys, np.int32).ravel(), np.array(packed, np.uint32).ravel(),
                      np.array(colors, np.uint32).ravel() if color else None)
    return vol


def _pose(eye, target=CENTRE):
    return ref_raycast.look_at_pinhole(eye, target, (0, 1, 0), 45.0, 2, 2)[1]


def _angle_deg(a, b):
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def _blocks(vol):
    return ref.from_arrays(vol.block_keys(), np.asarray(vol.native.map.download_tsdf()), vol.max_weight)


@pytest.mark.parametrize("width,height", [(1, 1), (17, 13), (64, 48)])
def test_raycast_matches_reference_and_sphere(ctx, width, height):
    vol = sphere_map()
    T = _pose(np.array([0.3, -0.2, 0.0]))
    focal = 60.0 * max(width, height) / 64
    intr = Intrinsics(width, height, focal, focal, (width - 1) / 2, (height - 1) / 2)
    vertex, normal, depth = vol.raycast(intr, T)
    r_vertex, r_normal, r_depth = ref.raycast(_blocks(vol), VOXEL, TRUNC, intr, T)
    hit, r_hit = depth > 0, r_depth > 0
    assert hit.any() and np.mean(hit != r_hit) <= 0.01  # silhouette pixels may differ
    assert np.array_equal(hit, np.isfinite(vertex[..., 0])) and np.array_equal(hit, np.isfinite(normal[..., 0]))
    both = hit & r_hit
    assert np.abs(vertex[both] - r_vertex[both]).max() <= 0.1 * VOXEL  # 0.1 voxel vs reference
    assert _angle_deg(normal[both], r_normal[both]).max() <= 2.0  # 2 degrees vs reference
    radial = vertex[hit] - CENTRE
    assert np.abs(np.linalg.norm(radial, axis=-1) - RADIUS).max() <= 0.1 * VOXEL  # on the analytic sphere
    assert _angle_deg(normal[hit], radial).max() <= 2.0
    cam_z = (vertex[hit] - T[:3, 3]) @ T[:3, 2]
    np.testing.assert_allclose(depth[hit], cam_z, atol=1e-5)


@pytest.mark.parametrize("width,height", [(1, 1), (17, 13), (64, 48)])
def test_hinted_raycast_matches_reference(ctx, width, height):
    vol = sphere_map()
    T = _pose(np.array([-0.2, 0.1, 0.05]))
    focal = 60.0 * max(width, height) / 64
    intr = Intrinsics(width, height, focal, focal, (width - 1) / 2, (height - 1) / 2)
    _, _, exact = vol.raycast(intr, T)
    rng = np.random.default_rng(width)
    noisy = np.maximum(exact + rng.normal(0, 0.01, exact.shape), 0)
    hint = np.where((rng.random(exact.shape) < 0.7) & (exact > 0), noisy, 0).astype(np.float32)
    _, _, depth = vol.raycast(intr, T, depth_hint_m=hint, hint_window_m=0.06)
    _, _, r_depth = ref.raycast(_blocks(vol), VOXEL, TRUNC, intr, T, hint_depth_m=hint, hint_window_m=0.06)
    assert np.mean((depth > 0) != (r_depth > 0)) <= 0.02
    both = (depth > 0) & (r_depth > 0)
    assert both.any() or width == 1  # a 1x1 image's hint may be one of the 30 % left out
    assert np.all(np.abs(depth[both] - r_depth[both]) <= 0.1 * VOXEL)
    near = ref_raycast.nearest_hint(hint)
    assert not np.any((depth > 0) & (near == 0))  # no hint in the 3x3 neighbourhood: no surface


def test_unallocated_map_and_depth_limits(ctx):
    empty = SparseTSDFVolume(VOXEL)
    vertex, _, depth = empty.raycast(Intrinsics(5, 3, 4.0, 4.0, 2.0, 1.0), np.eye(4))
    assert np.all(depth == 0) and np.all(np.isnan(vertex))
    vol = sphere_map()
    intr = Intrinsics(32, 24, 30.0, 30.0, 15.5, 11.5)
    T = _pose(np.array([0.0, 0.0, 0.0]))
    _, _, depth = vol.raycast(intr, T)
    nearest = depth[depth > 0].min()
    _, _, clipped = vol.raycast(intr, T, min_depth_m=0.0, max_depth_m=float(nearest) - 0.01)
    assert np.all(clipped == 0)


def test_render_modes_and_depth(ctx):
    vol = sphere_map(color=True)
    eye, target = np.array([0.4, -0.3, 0.1]), CENTRE
    image, gl_depth = vol.render(eye, target, fov_y_deg=50.0, width=48, height=40, near_m=0.1, far_m=5.0)
    hit = image.sum(axis=2) > 0
    assert 0.2 < hit.mean() < 0.9 and np.all(gl_depth[~hit] == 1.0) and np.all(gl_depth[hit] < 1.0)
    z = vol.last_render_eye_depth_m
    np.testing.assert_allclose(gl_depth[hit], ref_raycast.window_depth(z, 0.1, 5.0)[hit], atol=1e-6)
    colour, _ = vol.render(eye, target, fov_y_deg=50.0, width=48, height=40, near_m=0.1, far_m=5.0, mode="color")
    intr, T = ref_raycast.look_at_pinhole(eye, target, (0, 1, 0), 50.0, 48, 40)
    vertex, _, _ = vol.raycast(intr, T, min_depth_m=0.1, max_depth_m=5.0)
    expected = np.clip((vertex - CENTRE) / RADIUS * 127 + 128, 0, 255)
    ok = np.isfinite(vertex[..., 0]) & hit
    assert np.abs(colour[ok].astype(float) - expected[ok]).max() <= 0.75 * 127 * VOXEL / RADIUS + 1  # voxel colour


def test_block_range_bounds_every_hit(ctx):
    """Rays without a hint start and stop at their tile's block range (block_range.comp): the range
    never cuts a surface off, so the result equals the reference's full rays."""
    vol = sphere_map()
    intr = Intrinsics(80, 60, 70.0, 70.0, 39.5, 29.5)
    for eye in ([0.0, 0.0, 0.0], [0.9, -0.1, 1.4], [0.05, -0.03, 0.55]):  # the last one inside the band box
        T = _pose(np.array(eye))
        _, _, depth = vol.raycast(intr, T, min_depth_m=0.05)
        _, _, r_depth = ref.raycast(_blocks(vol), VOXEL, TRUNC, intr, T, min_depth_m=0.05)
        assert np.mean((depth > 0) != (r_depth > 0)) <= 0.01
