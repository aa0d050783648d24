"""Exact rendering: depth against analytic intersections, first-hit, normals, speed."""
import time

import numpy as np
import pytest

from vkfusion.camera import Intrinsics
from vkfusion.se3 import inverse
from vkfusion.synthetic import RoomScene, look_at, render
from vkfusion.synthetic.render import camera_rays

K_QVGA = Intrinsics(320, 240, 262.5, 262.5, 159.5, 119.5)


@pytest.fixture(scope="module")
def scene():
    return RoomScene()


def world_rays(K, T):
    return camera_rays(K) @ T[:3, :3].T


def test_depth_matches_ray_plane(scene):
    T = look_at([1.0, 0.2, 1.4], [2.0, 0.0, 1.5])
    view = render(scene, K_QVGA, T)
    d = world_rays(K_QVGA, T)
    t_wall = (2.0 - T[0, 3]) / d[:, 0]
    on_wall = np.abs(T[0, 3] + view.depth_m.ravel() * d[:, 0] - 2.0) < 1e-6
    assert on_wall.mean() > 0.9
    assert np.abs(view.depth_m.ravel()[on_wall] - t_wall[on_wall]).max() < 1e-4
    assert np.abs(view.depth_m.ravel()[on_wall] - t_wall[on_wall]).max() < 1e-9


def test_depth_matches_ray_sphere(scene):
    sphere = next(p for p in scene.primitives if p.name == "sphere")
    c, r = sphere.center_m, sphere.radius_m
    T = look_at(c + [0.3, -1.2, 0.5], c)
    view = render(scene, K_QVGA, T)
    d = world_rays(K_QVGA, T)
    oc = T[:3, 3] - c
    a, b, cc = np.sum(d * d, axis=1), d @ oc, oc @ oc - r * r
    disc = b * b - a * cc
    hit = view.label.ravel() == scene.names.index("sphere")
    assert hit.sum() > 5000
    t_sphere = (-b[hit] - np.sqrt(disc[hit])) / a[hit]
    assert np.abs(view.depth_m.ravel()[hit] - t_sphere).max() < 1e-6


@pytest.mark.parametrize("name", ["torus", "rounded_box", "cylinder", "ledge"])
def test_every_hit_is_on_the_surface(scene, name):
    prim = next(p for p in scene.primitives if p.name == name)
    T = look_at(prim.center_m + [0.8, -1.0, 0.9], prim.center_m)
    view = render(scene, K_QVGA, T)
    pts = T[:3, 3] + view.depth_m.reshape(-1, 1) * world_rays(K_QVGA, T)
    assert (view.label == scene.names.index(name)).sum() > 2000
    assert np.abs(scene.sdf(pts)).max() < 1e-6


def test_hits_are_first_hits(scene):
    T = look_at([1.2, -1.0, 1.2], [0.0, 0.0, 0.3])
    K = Intrinsics(80, 60, 65.6, 65.6, 39.5, 29.5)
    view = render(scene, K, T)
    d = world_rays(K, T)
    frac = np.linspace(0.02, 0.995, 60)
    pts = T[:3, 3] + (view.depth_m.reshape(-1, 1, 1) * frac[None, :, None]) * d[:, None, :]
    assert scene.sdf(pts).min() > 0.0


def test_normals_colour_and_incidence(scene):
    T = look_at([-1.3, -1.0, 1.3], [0.0, 0.0, 0.3])
    view = render(scene, K_QVGA, T)
    n = view.normal_cam.reshape(-1, 3).astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    rays = camera_rays(K_QVGA)
    assert np.all(np.sum(n * rays, axis=1) < 0.0)
    cos = -np.sum(n * rays, axis=1) / np.linalg.norm(rays, axis=1)
    np.testing.assert_allclose(view.cos_incidence.ravel(), cos, atol=1e-5)
    pts = T[:3, 3] + view.depth_m.reshape(-1, 1) * world_rays(K_QVGA, T)
    h = 1e-5
    grad = np.stack([(scene.sdf(pts + h * e) - scene.sdf(pts - h * e)) / (2 * h) for e in np.eye(3)], axis=1)
    smooth = np.abs(np.linalg.norm(grad, axis=1) - 1.0) < 1e-3
    agree = np.sum((grad @ T[:3, :3]) * n, axis=1)
    assert np.mean(agree[smooth] > 0.999) > 0.99
    assert view.color.dtype == np.uint8 and view.color.shape == (240, 320, 3)
    assert len(np.unique(view.color.reshape(-1, 3), axis=0)) >= 10
    np.testing.assert_array_equal(view.color.reshape(-1, 3), scene.color(pts))


def test_negative_fy_flips_the_image(scene):
    T = look_at([-1.3, -1.0, 1.3], [0.0, 0.0, 0.3])
    K = Intrinsics(64, 48, 52.5, 52.5, 31.5, 23.5)
    flipped = Intrinsics(64, 48, 52.5, -52.5, 31.5, 23.5)
    T_flip = T.copy()
    T_flip[:3, :3] = T[:3, :3] @ np.diag([-1.0, -1.0, 1.0]) @ np.diag([-1.0, 1.0, 1.0])
    a = render(scene, K, T)
    b = render(scene, flipped, T)
    np.testing.assert_allclose(b.depth_m, a.depth_m[::-1], atol=1e-9)


def test_camera_outside_free_space_is_rejected(scene):
    sphere = next(p for p in scene.primitives if p.name == "sphere")
    with pytest.raises(ValueError, match="free space"):
        render(scene, K_QVGA, look_at(sphere.center_m, [0.0, 0.0, 2.0]))
    with pytest.raises(ValueError):
        render(scene, K_QVGA, 2.0 * np.eye(4))


def test_pose_round_trip_projects_hits_back_to_pixels(scene):
    T = look_at([1.4, 0.8, 1.1], [0.0, 0.0, 0.3])
    view = render(scene, K_QVGA, T)
    pts = T[:3, 3] + view.depth_m.reshape(-1, 1) * world_rays(K_QVGA, T)
    cam = (inverse(T)[:3, :3] @ pts.T).T + inverse(T)[:3, 3]
    u = K_QVGA.fx * cam[:, 0] / cam[:, 2] + K_QVGA.cx
    v = K_QVGA.fy * cam[:, 1] / cam[:, 2] + K_QVGA.cy
    uu, vv = np.meshgrid(np.arange(320), np.arange(240))
    np.testing.assert_allclose(u, uu.ravel(), atol=1e-6)
    np.testing.assert_allclose(v, vv.ravel(), atol=1e-6)
    np.testing.assert_allclose(cam[:, 2], view.depth_m.ravel(), atol=1e-9)


def test_render_speed_report(scene, capsys):
    T = look_at([0.0, -1.1, 1.3], [0.0, 0.0, 0.3])
    lines = []
    for w, h in ((640, 480), (160, 120)):
        K = Intrinsics(w, h, 525.0 * w / 640, 525.0 * w / 640, (w - 1) / 2, (h - 1) / 2)
        render(scene, K, T)
        t0 = time.perf_counter()
        for _ in range(3):
            view = render(scene, K, T)
        lines.append(f"render {w}x{h}: {(time.perf_counter() - t0) / 3 * 1000:.1f} ms")
        assert view.depth_m.shape == (h, w)
    with capsys.disabled():
        print("\n" + "\n".join(lines))


def test_rounded_box_seen_from_inside_its_outer_box(scene):
    box = next(p for p in scene.primitives if p.name == "rounded_box")
    corner_local = box.half_m - 0.2 * box.rounding_m
    origin = box.center_m + box.rotation @ corner_local
    assert scene.sdf(origin) > 0.0
    dirs = np.random.default_rng(0).normal(size=(2000, 3))
    t = box.intersect(origin, dirs)
    hit = np.isfinite(t)
    assert hit.sum() > 200
    assert np.abs(box.sdf(origin + t[hit, None] * dirs[hit])).max() < 1e-8
    assert len(box.intersect(origin, np.zeros((0, 3)))) == 0
