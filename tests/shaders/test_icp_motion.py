"""Full coarse-to-fine ICP (vkfusion.icp.ICP) on analytically ray-cast scenes with known motion."""
from __future__ import annotations


import numpy as np
import pytest

from vkfusion.camera import Intrinsics
from vkfusion.engine import Buffer, CommandStream
from vkfusion.icp import ICP, pack_map
from vkfusion.se3 import exp_so3

# A box corner seen from inside along its diagonal (three planes x, y, z = 0.8 with inward normals,
# ~55 degrees incidence, 1.1..1.6 m away) with a sphere in front of it.
CORNER = [((-1, 0, 0), -0.8), ((0, -1, 0), -0.8), ((0, 0, -1), -0.8)]
SPHERE = (np.array([0.45, 0.5, 0.5]), 0.15)
WALL = [((0, 0, -1), -0.8)]


def looking_at_corner(t) -> np.ndarray:
    z = np.ones(3) / np.sqrt(3.0)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = t
    return T


def intrinsics(w: int) -> Intrinsics:
    s = w / 640
    return Intrinsics(w, w * 3 // 4, 525.0 * s, 525.0 * s, 319.5 * s, 239.5 * s)


def pose(rot_deg, trans_m) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = exp_so3(np.deg2rad(rot_deg))
    T[:3, 3] = trans_m
    return T


def render(intr: Intrinsics, T_world_cam: np.ndarray, planes=CORNER, sphere=SPHERE):
    """Ray-cast the scene: (H, W, 3) float32 vertex and normal maps in world, NaN where no hit."""
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    d_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], axis=-1)
    d = d_cam @ T_world_cam[:3, :3].T
    o = T_world_cam[:3, 3]
    t_best = np.full(u.shape, np.inf)
    n_best = np.full((*u.shape, 3), np.nan)
    for n, k in planes:
        n = np.asarray(n, np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (k - n @ o) / (d @ n)
        hit = (t > 0) & (t < t_best)
        t_best[hit], n_best[hit] = t[hit], n
    if sphere is not None:
        c, r = sphere
        b = d @ (o - c)
        a = np.sum(d * d, axis=-1)
        disc = b * b - a * (np.sum((o - c) ** 2) - r * r)
        t = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
        hit = (disc > 0) & (t > 0) & (t < t_best)
        t_best[hit] = t[hit]
        n_best[hit] = (o + t[hit, None] * d[hit] - c) / r
    vert = np.where(np.isfinite(t_best)[..., None], o + t_best[..., None] * d, np.nan)
    return vert.astype(np.float32), n_best.astype(np.float32)


def to_camera(vert, nrm, T_world_cam):
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    return ((vert - t) @ R).astype(np.float32), (nrm @ R).astype(np.float32)


def pose_error(T: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(translation error m, rotation error deg)."""
    dR = T[:3, :3].T @ T_true[:3, :3]
    angle = np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0)))
    return float(np.linalg.norm(T[:3, 3] - T_true[:3, 3])), float(angle)


A = looking_at_corner((0.05, -0.03, 0.02))
# (rotation vector in degrees, translation in m) in A's camera frame; norms up to 5 degrees / 5 cm
MOTIONS = [((3.0, -2.0, 2.5), (0.03, -0.02, 0.034)), ((-2.5, 3.5, -1.0), (-0.03, 0.025, -0.02)),
           ((1.0, 1.0, -4.8), (0.01, 0.045, 0.0))]


def track_motion(icp: ICP, intr: Intrinsics, motion):
    B = A @ pose(*motion)
    model_v, model_n = render(intr, A)
    live_v, live_n = to_camera(*render(intr, B), B)
    return icp.track_arrays(live_v, live_n, model_v, model_n, A, A), B


@pytest.fixture(scope="module")
def icp_320(ctx):
    return ICP(intrinsics(320), device=ctx)


@pytest.mark.parametrize("motion", MOTIONS, ids=["m0", "m1", "m2"])
def test_recovers_known_motion(icp_320, motion):
    result, B = track_motion(icp_320, intrinsics(320), motion)
    dt, dr = pose_error(result.T_world_cam, B)
    assert dt <= 1e-3 and dr <= 0.1  # brief: 1 mm / 0.1 degree
    assert not result.singular and not result.degenerate
    assert result.inlier_ratio > 0.8 and result.rms_residual_m < 1e-3
    assert result.condition_number < 1e4  # well-posed corner + sphere
    assert 3 < result.iterations <= 19
    assert result.stage_ms > 0.0


def test_per_level_live_arrays(icp_320):
    """Live pyramid rendered independently at each level's scaled intrinsics (not downsampled)."""
    intr = intrinsics(320)
    B = A @ pose(*MOTIONS[2])
    levels = [to_camera(*render(intr.scaled(l), B), B) for l in range(3)]
    assert [lv[0].shape[:2] for lv in levels] == [(240, 320), (120, 160), (60, 80)]
    model_v, model_n = render(intr, A)
    result = icp_320.track_arrays([lv[0] for lv in levels], [lv[1] for lv in levels], model_v, model_n, A, A)
    dt, dr = pose_error(result.T_world_cam, B)
    assert dt <= 1e-3 and dr <= 0.1


@pytest.mark.parametrize("model_level", [1, 2])
def test_recovers_known_motion_against_a_coarser_model(ctx, model_level):
    """The model raycast at pyramid level 1 or 2 (what KinectFusion's prediction_level gives);
    every live level associates with it (ICP_MODEL_SHIFT)."""
    intr = intrinsics(320)
    icp = ICP(intr, device=ctx, model_level=model_level)
    B = A @ pose(*MOTIONS[0])
    model_v, model_n = render(intr.scaled(model_level), A)
    live_v, live_n = to_camera(*render(intr, B), B)
    result = icp.track_arrays(live_v, live_n, model_v, model_n, A, A)
    dt, dr = pose_error(result.T_world_cam, B)
    assert dt <= 1e-3 and dr <= 0.1  # the same 1 mm / 0.1 degree as at full resolution
    assert not result.singular and not result.degenerate and result.inlier_ratio > 0.8
    with pytest.raises(ValueError, match="model_vertex must have shape"):
        icp.upload_model(*render(intr, A))  # level-0 maps where level-`model_level` ones belong
    with pytest.raises(ValueError, match="model_level"):
        ICP(intr, device=ctx, model_level=3)


def test_shared_reduction_path_recovers_motion(ctx):
    icp = ICP(intrinsics(160), device=ctx, use_subgroups=False)
    assert not icp.uses_subgroups
    result, B = track_motion(icp, intrinsics(160), MOTIONS[0])
    dt, dr = pose_error(result.T_world_cam, B)
    assert dt <= 1e-3 and dr <= 0.1


def test_a_single_plane_fixes_three_directions_and_leaves_three_at_the_prior(icp_320):
    """The wall z = 0.8 seen alone, the camera moved 1 cm and turned 1 degree: ICP recovers the
    distance to the wall and its tilt (tz, wx, wy) and leaves the in-plane motion (tx, ty) and the
    turn about the wall's normal (wz) at the start pose, reporting those three as weak."""
    intr = intrinsics(320)
    B = A @ pose((1.0, 0.5, 0.0), (0.01, 0.0, 0.01))
    model_v, model_n = render(intr, A, planes=WALL, sphere=None)
    live_v, live_n = to_camera(*render(intr, B, planes=WALL, sphere=None), B)
    result = icp_320.track_arrays(live_v, live_n, model_v, model_n, A, A)
    assert result.degenerate and not result.singular
    assert result.weak_directions.shape == (3, 6)
    assert np.all(np.abs(result.weak_directions[:, [0, 1, 5]]) < 0.05)  # none of wx, wy, tz is weak
    T = result.T_world_cam
    assert abs(T[2, 3] - B[2, 3]) < 1e-3  # the distance to the wall, 1 mm
    np.testing.assert_allclose(T[:3, 2] @ (0, 0, 1), B[:3, 2] @ (0, 0, 1), atol=2e-3)  # the view's tilt
    np.testing.assert_allclose(T[:2, 3], A[:2, 3], atol=1e-3)  # in-plane: the prior, not B (7 mm away)
    assert np.linalg.norm(B[:2, 3] - A[:2, 3]) > 5e-3


def wall_texture(vert: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 grey of a smooth texture on the wall (world x, y; 4-8 cm features), black
    where no surface was hit."""
    x, y = vert[..., 0].astype(np.float64), vert[..., 1].astype(np.float64)
    grey = 0.5 + 0.2 * np.sin(90.0 * x + 20.0 * y) + 0.2 * np.cos(60.0 * y - 30.0 * x)
    grey = np.where(np.isfinite(grey), grey, 0.0)
    return np.repeat(np.rint(255.0 * grey).astype(np.uint8)[..., None], 3, axis=-1)


def test_the_photometric_term_fixes_what_a_textured_plane_leaves_free(ctx):
    """The wall of the test above, textured: with the photometric term (the previous frame seen
    from A as reference), ICP recovers the in-plane motion and the turn about the normal too, to
    1 mm and 0.1 degree, and no direction is weak; without the term it keeps the prior (above)."""
    intr = intrinsics(320)
    icp = ICP(intr, device=ctx, photometric=True)
    B = A @ pose((1.0, 0.5, 0.0), (0.01, 0.0, 0.01))
    model_v, model_n = render(intr, A, planes=WALL, sphere=None)
    live_world_v, live_world_n = render(intr, B, planes=WALL, sphere=None)
    live_v, live_n = to_camera(live_world_v, live_world_n, B)
    icp.set_intensity(wall_texture(live_world_v), wall_texture(model_v), A)
    result = icp.track_arrays(live_v, live_n, model_v, model_n, A, A)
    assert result.photometric_pixels > 0.8 * result.inliers
    dt, dr = pose_error(result.T_world_cam, B)
    assert dt <= 1e-3 and dr <= 0.1, (dt, dr)
    assert not result.degenerate, result.weak_directions
    icp.set_intensity(wall_texture(live_world_v), None)  # no reference: depth alone, the prior in-plane
    alone = icp.track_arrays(live_v, live_n, model_v, model_n, A, A)
    assert alone.photometric_pixels == 0 and alone.degenerate
    assert pose_error(alone.T_world_cam, B)[0] > 5e-3


def test_the_photometric_term_needs_its_reference_at_the_model_pose(ctx):
    """A reference seen from another pose than the model maps' is not used."""
    intr = intrinsics(320)
    icp = ICP(intr, device=ctx, photometric=True)
    model_v, model_n = render(intr, A, planes=WALL, sphere=None)
    live_v, live_n = to_camera(model_v, model_n, A)
    icp.set_intensity(wall_texture(model_v), wall_texture(model_v), A @ pose((0.0, 0.0, 0.0), (0.01, 0.0, 0.0)))
    assert icp.track_arrays(live_v, live_n, model_v, model_n, A, A).photometric_pixels == 0
    with pytest.raises(ValueError, match="photometric=True"):
        ICP(intr, device=ctx, photometric=False).set_intensity(wall_texture(model_v))


def test_frame_to_frame(ctx, icp_320):
    intr = intrinsics(320)
    B = A @ pose(*MOTIONS[1])
    prev = [pack_map(name, m, (intr.height, intr.width)) for name, m in zip("vn", to_camera(*render(intr, A), A))]
    prev_bufs = [Buffer(ctx, p.nbytes, "device", "previous frame") for p in prev]
    for b, p in zip(prev_bufs, prev):
        b.upload(p)
    live = icp_320.upload_live(*to_camera(*render(intr, B), B))
    result = icp_320.track_frame_to_frame(*live, *prev_bufs, A)
    dt, dr = pose_error(result.T_world_cam, B)
    assert dt <= 1e-3 and dr <= 0.1


def test_all_invalid_live_is_singular(icp_320):
    intr = intrinsics(320)
    nan = np.full((intr.height, intr.width, 3), np.nan, np.float32)
    model_v, model_n = render(intr, A)
    result = icp_320.track_arrays(nan, nan, model_v, model_n, A, A)
    assert result.singular and result.inliers == 0 and result.inlier_ratio == 0.0
    np.testing.assert_array_equal(result.T_world_cam, A)


def test_bad_arguments_name_the_argument(icp_320, ctx):
    intr = intrinsics(320)
    good = np.zeros((intr.height, intr.width, 3), np.float32)
    with pytest.raises(ValueError, match="T_world_cam_init"):
        icp_320.track_arrays(good, good, good, good, np.ones((4, 4)), A)
    with pytest.raises(ValueError, match="model_vertex must have shape"):
        icp_320.track_arrays(good, good, good[:-1], good, A, A)
    with pytest.raises(ValueError, match="live_vertex must be float32"):
        icp_320.track_arrays(good.astype(np.float64), good, good, good, A, A)
    with pytest.raises(ValueError, match="live_vertex_maps"):
        icp_320.track([Buffer(ctx, 16)] * 3, [Buffer(ctx, 16)] * 3, *icp_320.upload_model(good, good), A, A)
    with pytest.raises(ValueError, match="iterations"):
        ICP(intr, iterations=(10, 5), device=ctx)
    with pytest.raises(ValueError, match="distance_threshold_m"):
        ICP(intr, distance_threshold_m=-1.0, device=ctx)


def test_track_640x480_recovers_motion(ctx):
    """Full-resolution coarse-to-fine tracking with the paper's iterations at every level, the finest included
    (ICP timings: stage_ms of tools/bench.py and summary.json)."""
    intr = intrinsics(640)
    icp = ICP(intr, iterations=(10, 5, 4), device=ctx, min_rotation_rad=1e-12, min_translation_m=1e-12)
    B = A @ pose(*MOTIONS[0])
    model_v, model_n = render(intr, A)
    live_v, live_n = to_camera(*render(intr, B), B)
    live, model = icp.upload_live(live_v, live_n), icp.upload_model(model_v, model_n)
    result = icp.track(*live, *model, A, A)
    dt, dr = pose_error(result.T_world_cam, B)
    assert result.iterations == 19 and dt <= 1e-3 and dr <= 0.1  # 1 mm / 0.1 degree


def _record(icp, ctx, rgb, T_previous):
    """record_intensity of one frame's colour (H, W, 3) uint8, as fusion does each frame."""
    from vkfusion.voxel_grid import pack_colors

    h, w = rgb.shape[:2]
    buf = Buffer(ctx, w * h * 4, "upload", "test colour")
    buf.upload(pack_colors(rgb))
    stream = CommandStream(ctx)
    stream.begin()
    icp.record_intensity(stream, buf, T_previous)
    stream.submit()
    stream.wait()


def test_the_reference_stays_while_the_camera_is_near_it_and_is_replaced_once_not(ctx):
    """With reference_max_m 5 cm and reference_max_deg 5: the first tracked frame's intensity is the
    reference; a frame 1 cm on keeps it, one 6 cm from it takes the previous frame's; an untracked
    frame drops it. With 0 the previous frame's is the reference every frame."""
    intr = intrinsics(32)
    grey = np.full((intr.height, intr.width, 3), 128, np.uint8)
    A1, A6 = A @ pose((0.0, 0.0, 0.0), (0.01, 0.0, 0.0)), A @ pose((0.0, 0.0, 0.0), (0.06, 0.0, 0.0))
    icp = ICP(intr, device=ctx, photometric=True, reference_max_m=0.05, reference_max_deg=5.0)
    every = ICP(intr, device=ctx, photometric=True, reference_max_m=0.0, reference_max_deg=0.0)
    steps = ((None, None, None), (A, A, A), (A1, A, A1), (A6, A6, A6), (None, None, None))
    for T_previous, kept, kept_every in steps:
        for k, expected in ((icp, kept), (every, kept_every)):
            _record(k, ctx, grey, T_previous)
            if expected is None:
                assert k.T_world_cam_reference is None
            else:
                np.testing.assert_array_equal(k.T_world_cam_reference, expected)
    with pytest.raises(ValueError, match="reference_max_m"):
        ICP(intr, device=ctx, photometric=True, reference_max_m=-0.1)


def test_a_reference_from_an_earlier_pose_fixes_what_the_plane_leaves_free(ctx):
    """The textured wall with its reference seen from A, the model predicted from A1 (the previous
    frame, 2 cm and a degree on, within reach of the reference) and the live frame at B: the
    photometric term projects into A's camera and recovers B to 1 mm and 0.1 degree."""
    intr = intrinsics(320)
    icp = ICP(intr, device=ctx, photometric=True, reference_max_m=0.1, reference_max_deg=10.0)
    A1 = A @ pose((0.5, 0.5, 0.0), (0.02, 0.0, 0.0))
    B = A1 @ pose((1.0, 0.5, 0.0), (0.01, 0.0, 0.01))
    reference_v, _ = render(intr, A, planes=WALL, sphere=None)
    model_v, model_n = render(intr, A1, planes=WALL, sphere=None)
    live_world_v, live_world_n = render(intr, B, planes=WALL, sphere=None)
    _record(icp, ctx, wall_texture(reference_v), None)
    _record(icp, ctx, wall_texture(model_v), A)
    _record(icp, ctx, wall_texture(live_world_v), A1)
    np.testing.assert_array_equal(icp.T_world_cam_reference, A)
    result = icp.track_arrays(*to_camera(live_world_v, live_world_n, B), model_v, model_n, A1, A1)
    assert result.photometric_pixels > 0.8 * result.inliers
    dt, dr = pose_error(result.T_world_cam, B)
    assert dt <= 1e-3 and dr <= 0.1, (dt, dr)
    assert not result.degenerate, result.weak_directions
