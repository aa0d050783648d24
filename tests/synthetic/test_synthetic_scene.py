"""RoomScene: exact SDF, colours, floor and the true mesh."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from vkfusion.synthetic import RoomScene


@pytest.fixture(scope="module")
def scene():
    return RoomScene()


def test_sdf_of_room_faces_and_sphere(scene):
    sphere = next(p for p in scene.primitives if p.name == "sphere")
    pts = np.array([[1.5, -1.2, 1.8], [0.0, 0.0, 2.5], sphere.center_m + [0.0, 0.0, sphere.radius_m + 0.1]])
    expected = [0.3, 0.1, 0.1]
    np.testing.assert_allclose(scene.sdf(pts), expected, atol=1e-12)
    assert scene.sdf(np.array([3.0, 0.0, 1.0])) == pytest.approx(-1.0)
    assert scene.sdf(sphere.center_m) == pytest.approx(-sphere.radius_m)


def test_sdf_accepts_any_leading_shape(scene):
    pts = np.random.default_rng(0).uniform([-2, -1.5, 0], [2, 1.5, 2.6], size=(4, 5, 3))
    assert scene.sdf(pts).shape == (4, 5)
    np.testing.assert_array_equal(scene.sdf(pts).ravel(), scene.sdf(pts.reshape(-1, 3)))
    with pytest.raises(ValueError):
        scene.sdf(np.zeros((3, 2)))


def test_sdf_is_euclidean_distance_in_free_space(scene):
    spacing = 0.02
    verts = scene.true_mesh(spacing).vertices
    pts = np.random.default_rng(1).uniform(scene.room_min_m, scene.room_max_m, size=(3000, 3))
    d = scene.sdf(pts)
    free = pts[d > 0.0]
    kd, _ = cKDTree(verts).query(free)
    assert np.all(np.abs(scene.sdf(free) - kd) < spacing)


def test_floor(scene):
    n, d = scene.floor_plane
    assert scene.floor_height_m == 0.0 and scene.up_axis == 2
    np.testing.assert_array_equal(n, [0.0, 0.0, 1.0])
    on_floor = np.array([[1.5, -1.2, 0.0], [-1.8, 1.0, 0.0]])
    np.testing.assert_allclose(scene.sdf(on_floor), 0.0, atol=1e-12)
    assert np.allclose(on_floor @ n + d, 0.0)
    assert scene.distance_to_surface(np.array([1.5, -1.2, 0.25])) == pytest.approx(0.25)


def test_distance_to_surface_is_abs_sdf(scene):
    pts = np.random.default_rng(2).uniform(-3, 3, size=(500, 3))
    np.testing.assert_array_equal(scene.distance_to_surface(pts), np.abs(scene.sdf(pts)))


def test_color_varies_and_is_uint8(scene):
    xs = np.linspace(-1.9, 1.9, 400)
    floor = np.stack([xs, np.full_like(xs, -1.2), np.zeros_like(xs)], axis=1)
    rgb = scene.color(floor)
    assert rgb.dtype == np.uint8 and rgb.shape == (400, 3)
    assert len(np.unique(rgb, axis=0)) == 2
    labels = scene.label(np.array([p.center_m for p in scene.primitives[1:]]))
    np.testing.assert_array_equal(labels, np.arange(1, len(scene.primitives)))


@pytest.mark.parametrize("spacing", [0.04, 0.02])
def test_true_mesh_is_closed_and_on_the_surface(scene, spacing):
    mesh = scene.true_mesh(spacing)
    assert mesh.is_watertight
    assert np.abs(scene.sdf(mesh.vertices)).max() < spacing / 2
    lo, hi = mesh.bounds
    np.testing.assert_allclose(lo, scene.room_min_m, atol=spacing)
    np.testing.assert_allclose(hi, scene.room_max_m, atol=spacing)
    c, n = mesh.triangles_center, mesh.face_normals
    outward = scene.sdf(c + 1e-3 * n) > scene.sdf(c - 1e-3 * n)
    assert outward.mean() > 0.999


def test_true_mesh_is_cached_copy(scene):
    a = scene.true_mesh(0.04)
    a.vertices += 1.0
    b = scene.true_mesh(0.04)
    assert np.abs(scene.sdf(b.vertices)).max() < 0.02
