"""Marching cubes over the sparse map (shaders/sparse_mc_*.comp) against the dense marching cubes of
the same voxels (itself checked against the numpy reference in test_marching_cubes.py): the same
welded mesh, across block seams, watertight on a closed surface."""
import numpy as np
import pytest
from test_sparse_raycast import CENTRE, RADIUS, TRUNC, VOXEL, sphere_map

from vkfusion import Intrinsics, SparseTSDFVolume, TSDFVolume
from vkfusion.marching_cubes import extract_sparse_mesh
from vkfusion.voxel_grid import pack_voxels, to_linear


def _dense_copy(vol, color=False):
    keys, voxel = vol.block_keys(), vol.voxel_size_m
    lo, hi = keys.min(axis=0) * 8 - 8, (keys.max(axis=0) + 2) * 8  # one empty block around
    shape = tuple(int(n) for n in hi - lo)
    dense = TSDFVolume(shape, voxel, tuple(lo * voxel), vol.truncation_m, vol.max_weight, color=color)
    t, w = vol.tsdf_region(lo * voxel, shape), vol.weight_region(lo * voxel, shape)
    dense.grid.upload_tsdf(pack_voxels(to_linear(t), to_linear(w), vol.max_weight))
    if color:
        from vkfusion.voxel_grid import pack_colors

        dense.grid.upload_color(pack_colors(to_linear(vol.color_region(lo * voxel, shape))))
    return dense


def _canonical(mesh):
    """Vertices sorted (rounded to 1e-6 m) and faces as sets of sorted vertex triples."""
    key = np.round(mesh.vertices, 6)
    order = np.lexsort(key.T[::-1])
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    faces = {tuple(f) for f in np.sort(rank[mesh.faces], axis=1)}
    return key[order], mesh.vertex_normals[order], faces, order


def test_same_mesh_as_dense_marching_cubes_and_watertight(ctx):
    vol = sphere_map(color=True)
    mesh, dense = vol.extract_mesh(), _dense_copy(vol, color=True).extract_mesh()
    assert len(mesh.vertices) == len(dense.vertices) > 2000 and len(mesh.faces) == len(dense.faces)
    v_s, n_s, f_s, o_s = _canonical(mesh)
    v_d, n_d, f_d, o_d = _canonical(dense)
    np.testing.assert_allclose(v_s, v_d, atol=2e-6)
    np.testing.assert_allclose(n_s, n_d, atol=1e-4)
    assert f_s == f_d  # the same triangles over the same welded vertices
    np.testing.assert_array_equal(mesh.visual.vertex_colors[o_s], dense.visual.vertex_colors[o_d])
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.area == pytest.approx(4 * np.pi * RADIUS**2, rel=0.02)
    outward = np.einsum("ij,ij->i", mesh.vertex_normals, mesh.vertices - CENTRE)
    assert (outward > 0).all()  # normals point to positive TSDF (out of the sphere)


def test_integrated_closed_surface_across_seams(ctx):
    """A sphere fused from 40 views of analytic depth (every part seen): blocks allocated by
    integration, the mesh welded over every block seam."""
    from vkfusion.reference.raycast import look_at_pinhole

    vol = SparseTSDFVolume(0.01)
    rng = np.random.default_rng(0)
    for _ in range(40):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        intr, T = look_at_pinhole(CENTRE + 1.0 * d, CENTRE, np.cross(d, [0.3, 1.0, 0.2]), 50.0, 96, 72)
        v, u = np.mgrid[0:72, 0:96].astype(np.float64)
        rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], -1) @ T[:3, :3].T
        oc = T[:3, 3] - CENTRE
        a, b, c = np.sum(rays * rays, -1), 2 * rays @ oc, oc @ oc - RADIUS**2
        disc = b * b - 4 * a * c
        depth = np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0).astype(np.float32)
        vol.integrate(depth, intr, T)
    mesh = vol.extract_mesh()
    keys = vol.block_keys()
    assert len(np.unique(keys, axis=0)) > 300  # the sphere spans hundreds of blocks, so many seams
    assert mesh.is_watertight and np.abs(np.linalg.norm(mesh.vertices - CENTRE, axis=1) - RADIUS).max() < 0.006
    assert len(_dense_copy(vol).extract_mesh().faces) == len(mesh.faces)


def test_min_weight_and_empty(ctx):
    vol = sphere_map()
    everything = vol.extract_mesh()
    assert len(extract_sparse_mesh(vol.native.map, min_weight=63.0).vertices) == 0  # every weight is 1 of 64
    assert len(extract_sparse_mesh(vol.native.map, min_weight=0.5).vertices) == len(everything.vertices)
    with pytest.raises(ValueError, match="min_weight"):
        extract_sparse_mesh(vol.native.map, min_weight=64.0)
    empty = SparseTSDFVolume(VOXEL).extract_mesh()
    assert len(empty.vertices) == 0 and len(empty.faces) == 0


def test_one_block(ctx):
    """A plane integrated from a tiny image: few blocks, every triangle index in range."""
    vol = SparseTSDFVolume(VOXEL, TRUNC)
    vol.integrate(np.full((3, 5), 0.9, np.float32), Intrinsics(5, 3, 3.0, 3.0, 2.0, 1.0), np.eye(4))
    mesh = vol.extract_mesh()
    dense = _dense_copy(vol).extract_mesh()
    assert len(mesh.vertices) == len(dense.vertices) > 0 and mesh.faces.max() < len(mesh.vertices)
