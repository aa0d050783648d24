"""Marching cubes on the GPU against the numpy reference, scikit-image and an analytic sphere."""
import functools
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree
from skimage.measure import marching_cubes as skimage_marching_cubes

from vkfusion import _native
from vkfusion.marching_cubes import extract_mesh, last_stage_ms
from vkfusion.reference import marching_cubes as ref
from vkfusion.voxel_grid import pack_colors, pack_voxels, to_linear, unpack_voxels

from data_paths import REPO_ROOT

VOXEL = 0.01
ORIGIN = (0.1, -0.2, 0.3)
MAX_WEIGHT = 64.0


def _grid(ctx, packed, colors=None):
    d = _native.GridDesc()
    d.resolution = packed.shape
    d.voxel_size_m = VOXEL
    d.origin_m = ORIGIN
    d.truncation_m = 0.04
    d.max_weight = MAX_WEIGHT
    d.color = colors is not None
    grid = _native.VoxelGrid(ctx, d)
    grid.upload_tsdf(to_linear(packed))
    if colors is not None:
        grid.upload_color(to_linear(colors))
    return grid


def _smooth_field(shape, seed):
    f = gaussian_filter(np.random.default_rng(seed).normal(size=shape), 1.5)
    return (f / np.abs(f).max()).astype(np.float32)


def _sphere(n, radius, trunc):
    x = (np.arange(n) + 0.5 - n / 2).astype(np.float32)
    sdf = np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + x[None, None, :] ** 2) - radius
    return np.clip(sdf / trunc, -1, 1).astype(np.float32)


def _to_world(index_vertices):
    return np.asarray(ORIGIN) + (index_vertices + 0.5) * VOXEL


def test_table_is_generated_and_checked():
    done = subprocess.run([sys.executable, str(REPO_ROOT / "tools" / "gen_mc_tables.py"), "--check"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("shape", [(2, 2, 2), (5, 7, 9), (33, 17, 20), (64, 64, 64), (70, 40, 3), (1, 6, 6)])
def test_matches_reference_exactly(ctx, shape):
    rng = np.random.default_rng(sum(shape))
    weight = rng.uniform(0.5, MAX_WEIGHT, shape).astype(np.float32)
    weight[rng.random(shape) < 0.02] = 0.0  # scattered unobserved voxels
    packed = pack_voxels(_smooth_field(shape, 1), weight, MAX_WEIGHT)
    mesh = extract_mesh(_grid(ctx, packed), min_weight=1.0)
    want = ref.marching_cubes(packed, VOXEL, ORIGIN, MAX_WEIGHT, min_weight=1.0)
    np.testing.assert_array_equal(mesh.faces, want.faces)  # same welding, order and winding
    np.testing.assert_allclose(mesh.vertices, want.vertices, atol=1e-6)  # float32 metres, ~1e-4 voxel
    if len(want.vertices):
        np.testing.assert_allclose(mesh.vertex_normals, want.normals, atol=1e-5)  # float32 rounding
        np.testing.assert_allclose(np.linalg.norm(mesh.vertex_normals, axis=1), 1.0, atol=1e-5)


@pytest.mark.parametrize("shape", [(2, 2, 2), (5, 7, 9), (33, 17, 20), (64, 64, 64)])
@pytest.mark.parametrize("field", ["random", "sphere"])
def test_matches_skimage(ctx, shape, field):
    if field == "sphere":
        tsdf = _sphere(max(shape), 0.3 * max(shape) + 0.2, 3.0)[: shape[0], : shape[1], : shape[2]]
        if shape == (2, 2, 2):
            tsdf = np.full(shape, 0.5, np.float32)
            tsdf[0, 0, 0] = -0.25
    else:
        tsdf = _smooth_field(shape, 7)
        if shape == (2, 2, 2):  # one cell: make sure it is crossed
            tsdf = np.random.default_rng(7).uniform(-1, 1, shape).astype(np.float32)
            tsdf[0, 0, 0], tsdf[1, 1, 1] = -0.6, 0.6
    packed = pack_voxels(tsdf, np.ones(shape, np.float32), MAX_WEIGHT)
    values = unpack_voxels(packed, MAX_WEIGHT)[0]  # the quantised TSDF the GPU sees
    mesh = extract_mesh(_grid(ctx, packed))
    for method in ("lorensen", "lewiner"):
        verts = skimage_marching_cubes(values, level=0.0, method=method)[0]
        # same vertex count within 1 % (and 1 vertex: Lewiner may add one inside an ambiguous cell)
        assert abs(len(mesh.vertices) - len(verts)) <= max(0.01 * len(verts), 1)
    distance, _ = cKDTree(mesh.vertices).query(_to_world(skimage_marching_cubes(values, 0.0, method="lorensen")[0]))
    assert distance.max() / VOXEL < 1e-4  # every skimage vertex has one of ours within 1e-4 voxels
    distance, _ = cKDTree(_to_world(verts)).query(mesh.vertices)
    assert np.quantile(distance / VOXEL, 0.99) < 1e-4  # and back (lewiner adds a few inner points)


def test_sphere_is_watertight_with_outward_normals(ctx, output_dir):
    n, radius = 128, 45.3  # voxels
    mesh = extract_mesh(_grid(ctx, pack_voxels(_sphere(n, radius, 4.0), np.ones((n,) * 3, np.float32), MAX_WEIGHT)))
    mesh.export(output_dir / "sphere.ply")
    r = radius * VOXEL
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert abs(mesh.area - 4 * np.pi * r**2) < 0.01 * 4 * np.pi * r**2  # area within 1 %
    assert abs(mesh.volume - 4 / 3 * np.pi * r**3) < 0.01 * 4 / 3 * np.pi * r**3  # positive: outward winding
    centre = np.asarray(ORIGIN) + n / 2 * VOXEL
    radial = (mesh.vertices - centre) / np.linalg.norm(mesh.vertices - centre, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", mesh.vertex_normals, radial).min() > 0.99  # gradient normals outwards
    face_normals_out = np.einsum("ij,ij->i", mesh.face_normals, radial[mesh.faces[:, 0]])
    assert face_normals_out.min() > 0.5  # every triangle winds outwards


def test_unobserved_cells_produce_nothing(ctx):
    n = 40
    tsdf = _sphere(n, 14.0, 3.0)
    weight = np.ones((n,) * 3, np.float32)
    weight[: n // 2] = 0.0  # x < 20 never observed
    mesh = extract_mesh(_grid(ctx, pack_voxels(tsdf, weight, MAX_WEIGHT)))
    assert len(mesh.faces) > 100
    first_observed_centre = ORIGIN[0] + (n // 2 + 0.5) * VOXEL
    assert mesh.vertices[:, 0].min() >= first_observed_centre - 1e-6  # nothing reaches into x < 20
    assert len(np.unique(mesh.faces)) == len(mesh.vertices)  # no vertex without a triangle
    low = pack_voxels(tsdf, np.full((n,) * 3, 2.0, np.float32), MAX_WEIGHT)
    assert len(extract_mesh(_grid(ctx, low), min_weight=2.5).vertices) == 0  # all below min_weight
    assert len(extract_mesh(_grid(ctx, low), min_weight=1.5).vertices) > 0


def test_colour_is_interpolated(ctx):
    shape = (20, 11, 13)
    packed = pack_voxels(_smooth_field(shape, 3), np.ones(shape, np.float32), MAX_WEIGHT)
    i, j, k = np.meshgrid(*[np.arange(s) for s in shape], indexing="ij")
    rgb = np.stack([i * 12, j * 20, 255 - k * 19], axis=-1).astype(np.uint8)
    mesh = extract_mesh(_grid(ctx, packed, pack_colors(rgb)))
    want = ref.marching_cubes(packed, VOXEL, ORIGIN, MAX_WEIGHT, colors=pack_colors(rgb))
    got = mesh.visual.vertex_colors[:, :3].astype(int)
    assert len(got) == len(want.colors) > 50
    assert np.abs(got - want.colors.astype(int)).max() <= 1  # float rounding of the blend at .5
    expected_red = (mesh.vertices[:, 0] - ORIGIN[0]) / VOXEL - 0.5  # red = 12 x, linear along x edges
    assert np.abs(got[:, 0] - 12 * expected_red).max() <= 0.5 + 1e-3  # rounding to uint8


def test_empty_volume_gives_empty_mesh(ctx):
    fresh = _native.VoxelGrid(ctx, _grid(ctx, np.zeros((9, 8, 7), np.uint32)).desc)  # cleared: unobserved
    for grid in (fresh, _grid(ctx, pack_voxels(np.full((9, 8, 7), -0.5, np.float32), np.ones((9, 8, 7)), 64.0))):
        mesh = extract_mesh(grid)
        assert mesh.vertices.shape == (0, 3) and mesh.faces.shape == (0, 3)


def test_bad_arguments_are_value_errors(ctx):
    grid = _grid(ctx, pack_voxels(np.ones((3, 3, 3), np.float32), np.ones((3, 3, 3)), MAX_WEIGHT))
    for bad in (-1.0, float("nan"), MAX_WEIGHT):
        with pytest.raises(ValueError, match="min_weight"):
            extract_mesh(grid, min_weight=bad)
    with pytest.raises(ValueError, match="VoxelGrid"):
        extract_mesh(np.zeros((3, 3, 3)))


def test_512_cubed_room(ctx):
    n = 512
    packed = np.empty((n, n, n), np.uint32)  # (Z, Y, X): C order is the GPU's linear order
    x = (np.arange(n, dtype=np.float32) + 0.5)
    for z0 in range(0, n, 64):
        z = x[z0 : z0 + 64, None, None]
        walls = functools.reduce(np.minimum, [x[None, None, :] - 20, 490 - x[None, None, :], x[None, :, None] - 30,
                                               480 - x[None, :, None], z - 10, 500 - z])  # inside the room > 0
        ball = np.sqrt((x[None, None, :] - 300) ** 2 + (x[None, :, None] - 200) ** 2 + (z - 260) ** 2) - 90
        sdf = np.minimum(walls, ball)
        packed[z0 : z0 + 64] = pack_voxels(np.clip(sdf / 4.0, -1, 1), np.ones_like(sdf), MAX_WEIGHT)
    grid = _grid(ctx, np.zeros((1, 1, 1), np.uint32))
    d = grid.desc
    d.resolution = (n, n, n)
    grid = _native.VoxelGrid(ctx, d)
    grid.upload_tsdf(packed.reshape(-1))
    del packed
    extract_mesh(grid)  # warm-up (pipeline compilation)
    start = time.perf_counter()
    mesh = extract_mesh(grid)
    wall_ms = 1e3 * (time.perf_counter() - start)
    print(f"512^3 room: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles, {wall_ms:.0f} ms wall, "
          f"GPU ms {({k: round(v, 1) for k, v in last_stage_ms().items()})}")
    assert mesh.is_watertight  # room walls and ball are both closed
    expected_area = 2 * (470 * 450 + 470 * 490 + 450 * 490) + 4 * np.pi * 90**2  # voxel units
    assert abs(mesh.area / VOXEL**2 - expected_area) < 0.01 * expected_area  # within 1 %
