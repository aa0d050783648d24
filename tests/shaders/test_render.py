"""Render (shaders/render.comp) of a look-at camera against the reference and the analytic sphere."""
import numpy as np
import pytest

from vkfusion import _native
from vkfusion.reference import raycast as ref
from vkfusion.voxel_grid import pack_colors, to_linear

from test_raycast import CENTRE, RADIUS, VOXEL, sphere_volume

EYE = CENTRE + np.array([0.2, 0.3, -1.0])
NEAR, FAR = 0.2, 5.0


def _analytic_eye_depth(width, height):
    intr, T = ref.look_at_pinhole(EYE, CENTRE, (0, 1, 0), 40.0, width, height)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], -1) @ T[:3, :3].T
    oc = EYE - CENTRE
    a, b, c = np.sum(d * d, -1), np.sum(d * oc, -1), oc @ oc - RADIUS**2
    disc = b * b - a * c
    return np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / a, 0.0)


def test_look_at_pinhole_matches_reference():
    cam = _native.LookAtCamera()
    cam.eye_m, cam.target_m, cam.up, cam.fov_y_deg = (1, 2, 3), (0, 0, 5), (0, 0, 1), 70.0
    cam.near_m, cam.far_m = 0.1, 10.0
    intr_n, T_n = _native.look_at_pinhole(cam, 31, 17)
    intr, T = ref.look_at_pinhole((1, 2, 3), (0, 0, 5), (0, 0, 1), 70.0, 31, 17)
    np.testing.assert_allclose(intr_n, [intr.fx, intr.fy, intr.cx, intr.cy], rtol=1e-6)
    np.testing.assert_allclose(np.reshape(T_n, (4, 4)), T, atol=1e-6)


@pytest.mark.parametrize("width,height", [(1, 1), (33, 21), (96, 64)])
def test_shaded_sphere_and_gl_depth(ctx, width, height):
    vol = sphere_volume()
    image, gl_depth = vol.render(EYE, CENTRE, (0, 1, 0), 40.0, width, height, NEAR, FAR, mode="shaded")
    assert image.shape == (height, width, 3) and image.dtype == np.uint8 and gl_depth.dtype == np.float32
    z = _analytic_eye_depth(width, height)
    hit = vol.last_render_eye_depth_m > 0
    assert np.mean(hit != (z > 0)) <= 0.03  # silhouette pixels may differ
    assert np.all(image[hit].max(axis=-1) >= 51) and np.all(image[~hit] == 0)  # ambient 0.2 * 255
    assert np.all(gl_depth[~hit] == 1.0)
    both = hit & (z > 0)
    expected = ref.window_depth(z, NEAR, FAR)
    slope = FAR * NEAR / ((FAR - NEAR) * z[both] ** 2)  # d(window depth) / d(eye depth)
    # 0.25 voxel of eye depth: the 0.1-voxel surface error grows along grazing rays at the silhouette
    assert np.all(np.abs(gl_depth[both] - expected[both]) <= 0.25 * VOXEL * slope + 1e-6)
    if width > 1:
        assert image[height // 2, width // 2].max() > 200  # the sphere faces the headlight at its centre


@pytest.mark.parametrize("mode", ["shaded", "normals"])
def test_render_matches_reference(ctx, mode):
    vol = sphere_volume()
    light = np.array([0.3, 0.5, -0.8]) / np.linalg.norm([0.3, 0.5, -0.8])
    image, _ = vol.render(EYE, CENTRE, (0, 1, 0), 40.0, 48, 40, NEAR, FAR, mode=mode, light_dir=light)
    intr, T = ref.look_at_pinhole(EYE, CENTRE, (0, 1, 0), 40.0, 48, 40)
    g = ref.Grid(vol.tsdf(), vol.weight(), vol.origin_m, VOXEL, vol.truncation_m)
    vertex, normal, _ = ref.raycast(g, intr, T, NEAR, FAR)
    expected = ref.shade(vertex, normal, mode, EYE, light)
    both = np.isfinite(vertex[..., 0]) & (vol.last_render_eye_depth_m > 0)
    assert both.sum() > 300
    assert np.abs(image[both].astype(int) - expected[both]).max() <= 3  # 2 degrees of normal ~ 3/255


def test_color_mode_shows_voxel_colour(ctx):
    vol = sphere_volume(color=True)
    rgb = np.zeros(vol.resolution + (3,), np.uint8)
    rgb[..., 0], rgb[..., 2] = 200, 40
    vol.grid.upload_color(pack_colors(to_linear(rgb)))
    image, _ = vol.render(EYE, CENTRE, (0, 1, 0), 40.0, 24, 16, NEAR, FAR, mode="color")
    hit = vol.last_render_eye_depth_m > 0
    assert hit.sum() > 20
    np.testing.assert_array_equal(image[hit], np.broadcast_to([200, 0, 40], (hit.sum(), 3)))  # exact copy
