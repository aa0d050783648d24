"""SyntheticSequence: frames, determinism, trajectory limits, first-camera frame, failure spec."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vkfusion import Frame
from vkfusion.se3 import inverse
from vkfusion.synthetic import FailureSpec, NoiseModel, SyntheticSequence


def small(**kwargs):
    args = dict(n_frames=40, width=160, height=120)
    args.update(kwargs)
    return SyntheticSequence(**args)


def step_sizes(poses):
    rel = np.linalg.inv(poses[:-1]) @ poses[1:]
    trans_m = np.linalg.norm(rel[:, :3, 3], axis=1)
    rot_deg = np.degrees(Rotation.from_matrix(rel[:, :3, :3]).magnitude())
    return trans_m, rot_deg


def test_frame_contents():
    seq = small()
    depth, color, T, stamp = seq.frame(3)
    assert depth.dtype == np.float32 and depth.shape == (120, 160)
    assert color.dtype == np.uint8 and color.shape == (120, 160, 3)
    assert T.dtype == np.float64 and T.shape == (4, 4)
    assert stamp == pytest.approx(3 / 30.0)
    np.testing.assert_array_equal(T, seq.poses[3])
    assert len(seq) == 40 and seq.poses.shape == (40, 4, 4)
    K = seq.intrinsics
    assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (160, 120, 131.25, 131.25, 79.5, 59.5)
    valid = depth > 0
    assert 0.9 < valid.mean() < 1.0
    assert 0.4 <= depth[valid].min() and depth.max() <= 4.5


def test_clean_depth_equals_render():
    seq = small(noise=None)
    depth, color, _, _ = seq.frame(5)
    view = seq.render(5)
    np.testing.assert_array_equal(depth, view.depth_m.astype(np.float32))
    np.testing.assert_array_equal(color, view.color)
    assert np.all(depth > 0)


def test_deterministic_per_seed_and_index():
    a, b, c = small(seed=4), small(seed=4), small(seed=5)
    later = a.frame(7)[0]
    b.frame(2)
    np.testing.assert_array_equal(b.frame(7)[0], later)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert not np.array_equal(c.frame(7)[0], later)
    assert not np.array_equal(a.frame(8)[0], later)
    np.testing.assert_array_equal(a.frame(-1)[0], a.frame(39)[0])
    with pytest.raises(IndexError):
        a.frame(40)


def test_trajectory_prefix_is_independent_of_length():
    np.testing.assert_array_equal(small(n_frames=10).poses, small(n_frames=40).poses[:10])


def test_orbit_speed_limits_and_view():
    seq = SyntheticSequence(n_frames=600, width=80, height=60, noise=None)
    trans_m, rot_deg = step_sizes(seq.poses)
    assert trans_m.max() <= 0.015 and rot_deg.max() <= 1.0
    assert trans_m.mean() > 0.003
    assert np.all(seq.scene.sdf(seq.poses[:, :3, 3]) > 0.2)
    for i in (0, 299, 599):
        view = seq.render(i)
        objects = view.label > 0
        assert objects.mean() > 0.15
        assert 1.0 <= np.median(view.depth_m[objects]) <= 3.0


def test_static_trajectory_and_pose_array():
    still = small(trajectory="static", n_frames=5)
    assert np.allclose(still.poses, still.poses[0])
    poses = small().poses[:5]
    given = small(trajectory=poses, n_frames=5)
    np.testing.assert_array_equal(given.poses, poses)
    with pytest.raises(ValueError):
        small(trajectory=poses, n_frames=6)
    with pytest.raises(ValueError):
        small(trajectory="spiral")
    inside = poses.copy()
    inside[:, :3, 3] = [-0.45, 0.25, 0.27]
    with pytest.raises(ValueError, match="free space"):
        small(trajectory=inside, n_frames=5)


def test_first_camera_frame():
    seq = small()
    rel = seq.poses_cam0
    np.testing.assert_allclose(rel[0], np.eye(4), atol=1e-12)
    np.testing.assert_allclose(seq.T_scene_cam0 @ rel[9], seq.poses[9], atol=1e-12)
    n, d = seq.floor_plane_cam0()
    view = seq.render(0)
    K = seq.intrinsics
    floor = view.label == 0
    v, u = np.nonzero(floor)
    z = view.depth_m[floor]
    pts = np.stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z], axis=1)
    on_floor = np.abs(pts @ n + d) < 1e-9
    assert on_floor.sum() > 2000
    scene_pts = pts[on_floor] @ seq.T_scene_cam0[:3, :3].T + seq.T_scene_cam0[:3, 3]
    np.testing.assert_allclose(scene_pts[:, 2], 0.0, atol=1e-9)
    mesh = seq.true_mesh_cam0(0.05)
    back = mesh.vertices @ seq.T_scene_cam0[:3, :3].T + seq.T_scene_cam0[:3, 3]
    assert np.abs(seq.scene.sdf(back)).max() < 0.025


def test_iteration_yields_frames():
    seq = small(n_frames=3)
    frames = list(seq)
    assert [f.index for f in frames] == [0, 1, 2]
    assert all(isinstance(f, Frame) for f in frames)
    np.testing.assert_array_equal(frames[2].depth_m, seq.frame(2)[0])
    np.testing.assert_array_equal(frames[2].T_world_cam_gt, seq.poses[2])


def test_failure_burst_and_jump():
    spec = FailureSpec(start=10, length=5, keep_fraction=0.05, jump_m=0.15, jump_deg=10.0)
    seq = small(failure=spec)
    base = small()
    valid = np.array([np.mean(seq.frame(i)[0] > 0) for i in range(8, 17)])
    normal = np.mean(base.frame(9)[0] > 0)
    assert np.all(valid[2:7] < 0.1 * normal) and np.all(valid[2:7] > 0.0)
    assert np.all(valid[[0, 1, 7, 8]] > 0.9 * normal)
    np.testing.assert_array_equal(seq.poses[:15], base.poses[:15])
    np.testing.assert_array_equal(seq.frame(9)[0], base.frame(9)[0])
    r = spec.resume
    jump = seq.poses[r][:3, 3] - base.poses[r][:3, 3]
    assert np.linalg.norm(jump) == pytest.approx(0.15)
    np.testing.assert_allclose(jump / 0.15, base.poses[r][:3, 0], atol=1e-12)
    yaw = Rotation.from_matrix(seq.poses[r][:3, :3] @ base.poses[r][:3, :3].T).as_rotvec()
    np.testing.assert_allclose(np.degrees(yaw), [0.0, 0.0, 10.0], atol=1e-9)
    J = seq.poses[r] @ inverse(base.poses[r])
    np.testing.assert_allclose(seq.poses[r:], J @ base.poses[r:], atol=1e-12)
    trans_m, rot_deg = step_sizes(seq.poses)
    assert trans_m[r - 1] > 0.13 and rot_deg[r - 1] > 9.0
    assert np.delete(trans_m, r - 1).max() <= 0.015


def test_failure_with_no_depth_at_all():
    seq = small(failure=FailureSpec(start=3, length=2, keep_fraction=0.0), n_frames=8)
    assert np.all(seq.frame(3)[0] == 0) and np.all(seq.frame(4)[0] == 0)
    assert np.mean(seq.frame(5)[0] > 0) > 0.9


@pytest.mark.parametrize("kwargs", [dict(start=0), dict(start=2, length=0), dict(start=2, keep_fraction=1.5)])
def test_invalid_failure_spec(kwargs):
    with pytest.raises(ValueError):
        FailureSpec(**kwargs)


def test_failure_must_end_inside_sequence():
    with pytest.raises(ValueError):
        small(n_frames=12, failure=FailureSpec(start=5, length=7))


@pytest.mark.parametrize("kwargs", [dict(n_frames=0), dict(seed=-1), dict(fps=0.0)])
def test_invalid_sequence_arguments(kwargs):
    with pytest.raises(ValueError):
        small(**kwargs)


def test_noise_none_and_custom_noise_model():
    clean = small(noise=None).frame(1)[0]
    noisy = small(noise=NoiseModel(missing_fraction=0.0, grazing_dropout=False)).frame(1)[0]
    valid = noisy > 0
    assert np.abs(noisy[valid] - clean[valid]).mean() < 0.02
    assert not np.array_equal(noisy, clean)
