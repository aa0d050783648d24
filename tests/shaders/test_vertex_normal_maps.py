"""shaders/vertex_normal_maps.comp: vertices against the float64 reference on the GPU's depth,
normals against the reference on the GPU's vertices, an analytic plane, invalid propagation."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import Intrinsics, SurfaceMeasurement
from vkfusion.reference import surface_measurement as ref


def _intrinsics(width: int, height: int, fy_sign: float = 1.0) -> Intrinsics:
    return Intrinsics(width, height, 0.8 * width + 1, fy_sign * 0.8 * width + 2, (width - 1) / 2 + 0.3, (height - 1) / 2)


def _angle_rad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a.astype(np.float64), b.astype(np.float64)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _as_map4(xyz_or_nan: np.ndarray) -> np.ndarray:
    valid = ~np.isnan(xyz_or_nan[..., 0])
    return np.concatenate([np.nan_to_num(xyz_or_nan), valid[..., None]], -1).astype(np.float32)


@pytest.mark.parametrize("width,height,levels,fy_sign", [(1, 1, 1, 1.0), (5, 3, 2, 1.0), (17, 13, 3, -1.0),
                                                         (640, 480, 3, 1.0)])
def test_matches_reference(ctx, width, height, levels, fy_sign):
    intr = _intrinsics(width, height, fy_sign)
    sm = SurfaceMeasurement(intr, levels=levels, device=ctx)
    out = sm.measure(ref.smooth_scene_depth_m(height, width, seed=7, hole_fraction=0.1))
    for level, maps in enumerate(out):
        vertices = ref.vertex_map(maps["depth_m"], intr.scaled(level))
        valid = vertices[..., 3] == 1.0
        np.testing.assert_array_equal(~np.isnan(maps["vertex_map"][..., 0]), valid)
        error = np.abs(maps["vertex_map"][valid] - vertices[valid][:, :3]).max(axis=-1, initial=0.0)
        assert np.all(error <= 1e-6 * vertices[valid][:, 2])  # 1e-6 x depth: float32 rounding of x, y
        normals = ref.normal_map(_as_map4(maps["vertex_map"]))
        n_valid = normals[..., 3] == 1.0
        np.testing.assert_array_equal(~np.isnan(maps["normal_map"][..., 0]), n_valid)
        # 1e-5 rad: float32 cross product and inversesqrt on identical inputs
        assert np.all(_angle_rad(maps["normal_map"][n_valid], normals[n_valid][:, :3]) <= 1e-5)
        np.testing.assert_allclose(np.linalg.norm(maps["normal_map"][n_valid], axis=-1), 1.0, atol=1e-6)


def _plane_depth(intr: Intrinsics, normal: np.ndarray, offset_m: float) -> np.ndarray:
    """Depth of the plane {p : normal . p = offset_m} seen by `intr`."""
    v, u = np.mgrid[0:intr.height, 0:intr.width]
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], -1)
    return (offset_m / (rays @ normal)).astype(np.float32)


@pytest.mark.parametrize("fy_sign", [1.0, -1.0])
@pytest.mark.parametrize("radius_px,margin_px,tol_rad", [(0, 0, 1e-4), (3, 3, 5e-4)])
def test_plane_normals(ctx, fy_sign, radius_px, margin_px, tol_rad):
    """Unfiltered: only float32 rounding (1e-4 rad). Filtered (default bilateral), at least
    `margin_px` from the border: the filter's slight bias on 1/linear depth (5e-4 rad)."""
    intr = _intrinsics(64, 48, fy_sign)
    normal = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    sm = SurfaceMeasurement(intr, levels=3, radius_px=radius_px, device=ctx)
    for maps in sm.measure(_plane_depth(intr, normal, offset_m=1.5)):
        n = maps["normal_map"]
        for border in (n[0], n[-1], n[:, 0], n[:, -1]):  # first and last row and column invalid
            assert np.all(np.isnan(border))
        m = 1 + margin_px
        inner = n[m:n.shape[0] - m, m:n.shape[1] - m]
        assert not np.any(np.isnan(inner))
        assert np.all(_angle_rad(inner, -normal) <= tol_rad)  # faces the camera: -normal
        assert np.all(np.sum(n[1:-1, 1:-1] * maps["vertex_map"][1:-1, 1:-1], -1) < 0.0)


def test_invalid_propagates(ctx):
    intr = _intrinsics(9, 7)
    depth = np.full((7, 9), 2.0, np.float32)
    depth[3, 4] = 0.0
    maps = SurfaceMeasurement(intr, levels=1, radius_px=0, device=ctx).measure(depth)[0]
    assert np.all(np.isnan(maps["vertex_map"][3, 4])) and np.count_nonzero(np.isnan(maps["vertex_map"][..., 0])) == 1
    invalid = np.isnan(maps["normal_map"][..., 0])
    expected = np.zeros((7, 9), bool)
    expected[0, :] = expected[-1, :] = expected[:, 0] = expected[:, -1] = True
    expected[3, 3:6] = expected[2:5, 4] = True  # the hole and its four neighbours, alike on each side
    np.testing.assert_array_equal(invalid, expected)
    np.testing.assert_allclose(maps["normal_map"][~expected], [[0.0, 0.0, -1.0]] * int((~expected).sum()), atol=1e-6)


def test_a_depth_edge_tilts_the_normals_on_both_sides_alike(ctx):
    """A vertical depth edge between two fronto-parallel planes: the columns either side of it get
    tilted normals (which ICP's angle test leaves out), left and right alike, and the others face
    the camera (forward differences tilted only the column left of the edge, a bias in yaw)."""
    intr = _intrinsics(10, 7)
    depth = np.full((7, 10), 2.0, np.float32)
    depth[:, 5:] = 1.0
    n = SurfaceMeasurement(intr, levels=1, radius_px=0, device=ctx).measure(depth)[0]["normal_map"]
    tilt_deg = np.degrees(_angle_rad(n[1:-1, 1:-1], np.array([0.0, 0.0, -1.0])))  # columns 1..8
    tilted = [u + 1 for u in range(8) if np.all(tilt_deg[:, u] > 45.0)]
    assert tilted == [4, 5], tilted
    assert np.all(tilt_deg[:, [0, 1, 2, 5, 6, 7]] < 1e-3)


def test_all_invalid(ctx):
    maps = SurfaceMeasurement(_intrinsics(17, 13), levels=3, device=ctx).measure(np.zeros((13, 17), np.float32))
    for level in maps:
        assert np.all(np.isnan(level["vertex_map"])) and np.all(np.isnan(level["normal_map"]))
        assert level["vertex_map"].shape == level["normal_map"].shape == level["depth_m"].shape + (3,)
        assert level["vertex_map"].dtype == np.float32


def test_native_maps_use_w_flag(ctx):
    """The GPU buffers (read by tracking) hold vec4 with w = 1 valid, (0, 0, 0, 0) invalid."""
    intr = _intrinsics(6, 4)
    depth = np.full((4, 6), 1.0, np.float32)
    depth[0, 0] = 0.0
    sm = SurfaceMeasurement(intr, levels=1, radius_px=0, device=ctx)
    sm.measure(depth)
    vertices = sm.native.vertex_map(0).download(6 * 4 * 16).view(np.float32).reshape(4, 6, 4)
    np.testing.assert_array_equal(vertices[0, 0], [0.0, 0.0, 0.0, 0.0])
    assert np.all(vertices.reshape(-1, 4)[1:, 3] == 1.0)
    normals = sm.native.normal_map(0).download(6 * 4 * 16).view(np.float32).reshape(4, 6, 4)
    for border in (normals[0], normals[-1], normals[:, 0], normals[:, -1]):
        np.testing.assert_array_equal(border, np.zeros_like(border))
    assert np.all(normals[1:-1, 1:-1, 3] == 1.0)


def test_whole_stage_matches_reference_chain(ctx):
    """GPU stage against vkfusion.reference.surface_measurement end to end at 640x480."""
    intr = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    depth = ref.smooth_scene_depth_m(480, 640, seed=11)
    out = SurfaceMeasurement(intr, device=ctx).measure(depth)
    expected = ref.surface_measurement(depth, intr, 3, 4.5, 0.03, 3)
    for maps, want in zip(out, expected):
        np.testing.assert_allclose(maps["depth_m"], want["depth_m"], rtol=0, atol=1e-5)  # bilateral tolerance
        valid = want["vertex_map"][..., 3] == 1.0
        np.testing.assert_allclose(maps["vertex_map"][valid], want["vertex_map"][valid][:, :3], rtol=0, atol=3e-5)
        n_valid = want["normal_map"][..., 3] == 1.0
        np.testing.assert_array_equal(~np.isnan(maps["normal_map"][..., 0]), n_valid)
        # 2e-3 rad: the filter's ~2e-6 m float differences between neighbours ~2 mm apart tilt
        # noisy normals (seen: 7e-4 at level 0); the normal kernel alone is held to 1e-5 above
        assert np.all(_angle_rad(maps["normal_map"][n_valid], want["normal_map"][n_valid][:, :3]) <= 2e-3)


def test_record_into_caller_stream(ctx):
    """The pipeline path: upload, record into the caller's stream, read the GPU buffers."""
    from vkfusion.engine import CommandStream

    intr = _intrinsics(40, 30)
    sm = SurfaceMeasurement(intr, levels=2, device=ctx)
    raw = np.full((30, 40), 7500, np.uint16)
    sm.upload_depth_raw(raw, depth_scale=5000.0, depth_min_m=0.0, depth_max_m=4.0)
    stream = CommandStream(ctx)
    stream.begin()
    sm.record(stream)
    stream.submit()
    stream.wait()
    assert stream.stage_ms["surface_measurement"] > 0.0
    np.testing.assert_array_equal(sm.raw_depth_m(), np.full((30, 40), 7500 * (np.float32(1) / np.float32(5000))))
    coarse = sm.native.depth(1).download(20 * 15 * 4).view(np.float32)
    np.testing.assert_allclose(coarse, 1.5, rtol=0, atol=1e-6)  # a constant image filters to itself


def test_map_levels_computes_only_the_levels_asked_for(ctx):
    """record(map_levels={1, 2}): levels 1 and 2 get this frame's maps, level 0 keeps the last."""
    intr = _intrinsics(33, 21)
    sm = SurfaceMeasurement(intr, levels=3, device=ctx)
    first = sm.measure(ref.smooth_scene_depth_m(21, 33, seed=1, hole_fraction=0.1))
    full = sm.measure(ref.smooth_scene_depth_m(21, 33, seed=2, hole_fraction=0.1))
    sm.measure(ref.smooth_scene_depth_m(21, 33, seed=1, hole_fraction=0.1))
    out = sm.measure(ref.smooth_scene_depth_m(21, 33, seed=2, hole_fraction=0.1), map_levels={1, 2})
    np.testing.assert_array_equal(out[0]["vertex_map"], first[0]["vertex_map"])
    np.testing.assert_array_equal(out[0]["depth_m"], full[0]["depth_m"])  # depth: every level
    for level in (1, 2):
        for key in ("vertex_map", "normal_map", "depth_m"):
            np.testing.assert_array_equal(out[level][key], full[level][key])
    with pytest.raises(ValueError, match="level must be"):
        sm.measure(ref.smooth_scene_depth_m(21, 33, seed=2), map_levels={3})
