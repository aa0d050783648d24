"""Raycast (shaders/raycast.comp) against the numpy reference and analytic surfaces."""
import time

import numpy as np
import pytest

from vkfusion import Intrinsics, TSDFVolume
from vkfusion.reference import raycast as ref
from vkfusion.reference.tsdf import voxel_centres
from vkfusion.voxel_grid import pack_voxels, to_linear

VOXEL = 0.02
TRUNC = 0.08
CENTRE = np.array([0.05, -0.03, 1.0])
RADIUS = 0.3


def sphere_volume(res=48, color=False):
    """Volume filled from the analytic SDF of a sphere; weight 1 where sdf >= -truncation, else 0."""
    origin = CENTRE - 0.5 * res * VOXEL
    vol = TSDFVolume(res, VOXEL, tuple(origin), TRUNC, max_weight=64.0, color=color)
    sdf = np.linalg.norm(voxel_centres((res,) * 3, origin, VOXEL) - CENTRE, axis=-1) - RADIUS
    tsdf = np.clip(sdf / TRUNC, -1, 1).astype(np.float32)
    weight = (sdf >= -TRUNC).astype(np.float32)
    vol.grid.upload_tsdf(pack_voxels(to_linear(tsdf), to_linear(weight), 64.0))
    return vol


def _pose(eye, target=CENTRE):
    return ref.look_at_pinhole(eye, target, (0, 1, 0), 45.0, 2, 2)[1]


def _angle_deg(a, b):
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


@pytest.mark.parametrize("width,height", [(1, 1), (17, 13), (64, 48)])
def test_raycast_matches_reference_and_sphere(ctx, width, height):
    vol = sphere_volume()
    T = _pose(np.array([0.3, -0.2, 0.0]))
    focal = 60.0 * max(width, height) / 64
    intr = Intrinsics(width, height, focal, focal, (width - 1) / 2, (height - 1) / 2)
    vertex, normal, depth = vol.raycast(intr, T)
    g = ref.Grid(vol.tsdf(), vol.weight(), vol.origin_m, VOXEL, TRUNC)
    r_vertex, r_normal, r_depth = ref.raycast(g, intr, T)
    hit, r_hit = depth > 0, r_depth > 0
    assert hit.any() and np.mean(hit != r_hit) <= 0.01  # silhouette pixels may differ
    assert np.array_equal(hit, np.isfinite(vertex[..., 0])) and np.array_equal(hit, np.isfinite(normal[..., 0]))
    both = hit & r_hit
    assert np.abs(vertex[both] - r_vertex[both]).max() <= 0.1 * VOXEL  # 0.1 voxel vs reference
    assert _angle_deg(normal[both], r_normal[both]).max() <= 2.0  # 2 degrees vs reference
    radial = vertex[hit] - CENTRE
    assert np.abs(np.linalg.norm(radial, axis=-1) - RADIUS).max() <= 0.1 * VOXEL  # on the analytic sphere
    assert _angle_deg(normal[hit], radial).max() <= 2.0  # analytic normal
    cam_z = (vertex[hit] - T[:3, 3]) @ T[:3, 2]
    np.testing.assert_allclose(depth[hit], cam_z, atol=1e-5)  # depth = camera z of the vertex


@pytest.mark.parametrize("width,height", [(1, 1), (17, 13), (64, 48)])
def test_depth_hint_gives_the_same_surface(ctx, width, height):
    """With the measured depth as a hint (noisy, with holes and far outliers) the surface matches the
    reference with the same hint, and the hint-less raycast where the hint is near the surface."""
    vol = sphere_volume()
    T = _pose(np.array([0.3, -0.2, 0.0]))
    focal = 60.0 * max(width, height) / 64
    intr = Intrinsics(width, height, focal, focal, (width - 1) / 2, (height - 1) / 2)
    _, _, exact = vol.raycast(intr, T)
    rng = np.random.default_rng(width)
    hint = (exact + rng.normal(0, 0.005, exact.shape) * (exact > 0)).astype(np.float32)
    hint[rng.random(hint.shape) < 0.2] = 0.0  # holes: the 3x3 neighbourhood covers most of them
    hint = np.maximum(hint, 0.0)
    far = rng.random(hint.shape) < 0.05
    hint[far] = 5.0  # outliers far behind the surface: those pixels must find nothing
    vertex, normal, depth = vol.raycast(intr, T, depth_hint_m=hint, hint_window_m=0.1)
    g = ref.Grid(vol.tsdf(), vol.weight(), vol.origin_m, VOXEL, TRUNC)
    r_vertex, _, r_depth = ref.raycast(g, intr, T, hint_depth_m=hint, hint_window_m=0.1)
    hit, r_hit = depth > 0, r_depth > 0
    assert np.mean(hit != r_hit) <= 0.01  # silhouette pixels may differ
    both = hit & r_hit
    assert np.abs(vertex[both] - r_vertex[both]).max() <= 0.1 * VOXEL  # 0.1 voxel vs reference
    near = ref.nearest_hint(hint)
    found = hit & (exact > 0)
    np.testing.assert_allclose(depth[found], exact[found], atol=0.1 * VOXEL)  # same surface as without a hint
    assert not np.any(hit & (near > exact + 0.2))  # no surface is searched for 10 cm beyond the window
    with pytest.raises(ValueError, match="hint_window_m"):
        vol.raycast(intr, T, depth_hint_m=hint, hint_window_m=0.0)
    with pytest.raises(ValueError, match="depth_hint_m"):
        vol.raycast(intr, T, depth_hint_m=hint[:, :-1] if width > 1 else np.zeros((2, 2), np.float32))


def test_raycast_of_integrated_plane_within_1mm(ctx):
    intr = Intrinsics(80, 60, 70.0, 70.0, 39.5, 29.5)
    vol = TSDFVolume(64, 0.025, (-0.8, -0.8, 0.4), truncation_m=0.075, max_weight=32.0)  # covers the frustum
    T = np.eye(4)
    T[:3, 3] = (0.01, -0.02, 0.03)
    plane_z = 1.2345
    vol.integrate(np.full((60, 80), plane_z - 0.03, np.float32), intr, T)
    vertex, normal, depth = vol.raycast(intr, T)
    assert np.all(depth[1:-1, 1:-1] > 0)  # samples over the observed corners reach the frustum's rim
    inner = np.zeros(depth.shape, bool)  # pixels whose samples keep 2 voxels from the frustum's rim
    inner[4:-4, 4:-4] = True
    assert np.abs(depth[inner] - (plane_z - 0.03)).max() <= 1e-3  # 1 mm
    assert np.abs(vertex[inner][:, 2] - plane_z).max() <= 1e-3
    # on the image border some corners lie outside the frustum: at most 0.3 voxel off
    assert np.abs(depth[depth > 0] - (plane_z - 0.03)).max() <= 0.3 * 0.025
    assert _angle_deg(normal[inner], np.array([0.0, 0.0, -1.0])).max() <= 2.0
    assert _angle_deg(normal[depth > 0], np.array([0.0, 0.0, -1.0])).max() <= 12.0  # one-sided at the rim


def test_unobserved_volume_has_no_surface(ctx):
    vol = TSDFVolume((9, 7, 5), 0.05, (-0.2, -0.2, 0.5), 0.1, 16.0)
    vertex, normal, depth = vol.raycast(Intrinsics(5, 3, 4.0, 4.0, 2.0, 1.0), np.eye(4))
    assert np.all(depth == 0) and np.all(np.isnan(vertex)) and np.all(np.isnan(normal))


def test_depth_limits_clip_hits(ctx):
    vol = sphere_volume()
    intr = Intrinsics(32, 24, 30.0, 30.0, 15.5, 11.5)
    T = _pose(np.array([0.0, 0.0, 0.0]))
    _, _, depth = vol.raycast(intr, T)
    nearest = depth[depth > 0].min()
    _, _, clipped = vol.raycast(intr, T, min_depth_m=0.0, max_depth_m=float(nearest) - 0.01)
    assert np.all(clipped == 0)


def test_512_cubed_integrates_and_raycasts(ctx):
    intr = Intrinsics(320, 240, 262.5, 262.5, 159.5, 119.5)
    vol = TSDFVolume(512, 3.0 / 512, (-1.5, -1.5, 0.0), truncation_m=0.03, max_weight=64.0)
    depth = np.full((240, 320), 2.0, np.float32)
    start = time.perf_counter()
    vol.integrate(depth, intr, np.eye(4))
    integrate_ms = vol.last_stage_ms["tsdf_integrate"]
    _, _, d = vol.raycast(intr, np.eye(4))
    print(f"512^3 at 320x240: integrate {integrate_ms:.0f} ms, raycast {vol.last_stage_ms['raycast']:.0f} ms (GPU), "
          f"{time.perf_counter() - start:.1f} s wall")
    assert np.all(d[8:-8, 8:-8] > 0) and np.abs(d[d > 0] - 2.0).max() <= 1e-3
