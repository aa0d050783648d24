"""Viewer camera math: projections agree with the pinhole model and the render() depth convention."""
import numpy as np
import pytest

from vkfusion.camera import Intrinsics
from vkfusion.viewer.camera import (OrbitCamera, first_view_box, look_at_matrix, pinhole_projection, tracked_camera,
                                   window_depth)

INTR = Intrinsics(160, 120, 131.25, 131.25, 79.5, 59.5)


def _project(P, x):
    c = P @ np.r_[x, 1.0]
    return c[:3] / c[3]


def test_pinhole_projection_lands_on_the_pixel_and_depth():
    x = np.array([0.3, -0.2, 1.7])
    ndc = _project(pinhole_projection(INTR, 0.1, 10.0), x)
    u = (ndc[0] + 1) / 2 * INTR.width - 0.5
    v_gl = (ndc[1] + 1) / 2 * INTR.height - 0.5
    assert u == pytest.approx(INTR.fx * x[0] / x[2] + INTR.cx)
    assert INTR.height - 1 - v_gl == pytest.approx(INTR.fy * x[1] / x[2] + INTR.cy)
    assert (ndc[2] + 1) / 2 == pytest.approx(float(window_depth(np.array(1.7), 0.1, 10.0)), abs=1e-6)


def test_window_depth_range_and_background():
    d = window_depth(np.array([0.0, 0.1, 10.0, 20.0, 1.0]), 0.1, 10.0)
    assert d.dtype == np.float32
    np.testing.assert_allclose(d[:4], [1.0, 0.0, 1.0, 1.0], atol=1e-6)
    assert 0.0 < d[4] < 1.0


def test_tracked_camera_looks_along_the_optical_axis():
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    cam = tracked_camera(INTR, T, 160, 120)
    V = cam.view_matrix()
    ahead = V @ np.array([1.0, 2.0, 5.0, 1.0])
    below = V @ np.array([1.0, 2.5, 3.0, 1.0])
    assert ahead[2] == pytest.approx(-2.0) and below[1] == pytest.approx(-0.5)
    assert cam.fov_y_deg == pytest.approx(np.degrees(2 * np.arctan(60 / 131.25)))


def test_orbit_camera_drag_and_scroll():
    orbit = OrbitCamera(target_m=(0, 0, 1.5), distance_m=2.0)
    before = orbit.eye_m()
    orbit.drag(100, 0)
    assert np.linalg.norm(orbit.eye_m() - (0, 0, 1.5)) == pytest.approx(2.0)
    assert np.linalg.norm(orbit.eye_m() - before) > 0.5
    orbit.scroll(2)
    assert np.linalg.norm(orbit.eye_m() - (0, 0, 1.5)) == pytest.approx(2.0 * 0.81)
    M = look_at_matrix(orbit.eye_m(), orbit.target_m, orbit.up)
    np.testing.assert_allclose(M[:3, :3] @ M[:3, :3].T, np.eye(3), atol=1e-12)


def test_look_at_rejects_degenerate_input():
    with pytest.raises(ValueError, match="target_m - eye_m"):
        look_at_matrix((0, 0, 0), (0, 0, 0), (0, 1, 0))
    with pytest.raises(ValueError, match="up x forward"):
        look_at_matrix((0, 0, 0), (0, 1, 0), (0, 1, 0))


def test_first_view_box_is_the_first_cameras_frustum_within_the_depth_limits():
    lo, hi = first_view_box(INTR, 0.2, 4.0)
    assert lo[2] == pytest.approx(0.2) and hi[2] == pytest.approx(4.0)
    assert hi[0] == pytest.approx((159.5 - 79.5) * 4.0 / 131.25) and lo[1] == pytest.approx(-60.0 * 4.0 / 131.25)
    orbit = OrbitCamera()
    orbit.aim_at(lo, hi)
    np.testing.assert_allclose(orbit.target_m, (lo + hi) / 2)
    assert orbit.distance_m == pytest.approx(1.2 * np.max(hi - lo))


def test_the_free_camera_aims_at_the_sparse_maps_bounds_once_it_has_some():
    from types import SimpleNamespace

    from vkfusion.viewer.views import ModelViews, ViewState

    bounds = [None]
    fusion = SimpleNamespace(volume=SimpleNamespace(bounds_m=lambda: bounds[0]), reset=lambda: None)
    views = ModelViews(ViewState(160, 120, False), aimed=False)
    views.render = lambda fusion: {}
    result = SimpleNamespace(T_world_cam=np.eye(4))
    frame = SimpleNamespace(T_world_cam_gt=None)
    views.after_frame(fusion, frame, result)  # an empty map: the orbit stays where it was
    assert not views.aimed and tuple(views.state.orbit.target_m) == (0.0, 0.0, 1.5)
    bounds[0] = (np.array([-2.0, -1.0, 1.0]), np.array([2.0, 1.0, 5.0]))
    views.after_frame(fusion, frame, result)
    assert views.aimed and tuple(views.state.orbit.target_m) == (0.0, 0.0, 3.0)
    assert views.state.orbit.distance_m == pytest.approx(4.8)
    views.state.orbit.scroll(3)
    views.after_frame(fusion, frame, result)  # aimed once: the user's zoom is kept
    assert views.state.orbit.distance_m == pytest.approx(4.8 * 0.9 ** 3)
    bounds[0] = None
    views.reset(fusion)  # the map is empty again: aim after the next frame that leaves blocks
    assert not views.aimed
