"""LoopClosure's choice of what to verify and what to accept: candidates (look-alike keyframes and
keyframes near the tracked pose), their maps from the stored depth, and is_plausible (a verified
match may correct only what tracking could have drifted since the matched keyframe:
LoopClosureConfig.max_drift_share of the path walked and turned)."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.camera import Intrinsics
from vkfusion.config import FusionConfig, LoopClosureConfig, RelocalisationConfig
from vkfusion.frame import Frame
from vkfusion.se3 import exp_se3
from vkfusion.reference.surface_measurement import smooth_scene_depth_m
from vkfusion.tracking.loop_closure import LoopClosure
from vkfusion.tracking.relocalisation import KeyframeDatabase

from keyframe_scene import INTR, yaw_pose


def walk(loops: LoopClosure, steps: int, step_m: float, turn_deg: float) -> np.ndarray:
    """Keyframes `steps` apart by step_m along x and turn_deg about y; returns the last pose."""
    T = np.eye(4)
    loops.keyframe_added(T, None)
    for _ in range(steps):
        T = T @ exp_se3(np.array([0.0, np.radians(turn_deg), 0.0, step_m, 0.0, 0.0]))
        loops.keyframe_added(T, np.eye(6))
    return T


def test_a_correction_within_the_drift_share_of_the_path_is_plausible():
    """10 keyframes 0.3 m and 6 degrees apart: 3 m walked and 60 degrees turned since keyframe 0,
    so at 10 % it may correct 0.32 m (with the 2 cm minimum) and 7 degrees (with the 1 degree)."""
    loops = LoopClosure(LoopClosureConfig(max_drift_share=0.1), Intrinsics(100, 100, 100.0, 100.0, 49.5, 49.5))
    T = walk(loops, 10, 0.3, 6.0)
    assert loops.is_plausible(0, T, 0.30, 6.5)
    assert not loops.is_plausible(0, T, 0.40, 2.0)  # farther than the camera could have drifted
    assert not loops.is_plausible(0, T, 0.05, 8.0)  # turned more
    assert not loops.is_plausible(8, T, 0.30, 6.5)  # from keyframe 8 the path is 0.6 m and 12 degrees
    assert loops.is_plausible(8, T, 0.07, 2.0)


def test_a_look_alike_room_turned_round_is_not_a_loop():
    """The house walk's false match: 9.8 m and 179 degrees after 12 m and 300 degrees of walk."""
    loops = LoopClosure(LoopClosureConfig(), Intrinsics(100, 100, 100.0, 100.0, 49.5, 49.5))
    T = walk(loops, 40, 0.3, 7.5)
    assert not loops.is_plausible(0, T, 9.8, 178.7)


def _database(config: LoopClosureConfig, views: list[np.ndarray], poses: list[np.ndarray]):
    """A LoopClosure and its KeyframeDatabase with one keyframe per (view, pose), each fused."""
    loops = LoopClosure(config, INTR)
    keyframes = KeyframeDatabase(INTR, RelocalisationConfig(), 0.3, 8.0)
    for k, (depth, T) in enumerate(zip(views, poses)):
        assert keyframes.offer(depth, T)
        loops.keyframe_added(T, None if k == 0 else np.eye(6))
        loops.frame_fused(k, Frame(k, k / 30.0, depth), (0.3, 8.0), False, T)
    return loops, keyframes


BASE = smooth_scene_depth_m(INTR.height, INTR.width, seed=0, hole_fraction=0.0)
UNSEEN = (BASE[::-1, ::-1] * 0.5).astype(np.float32)  # fern codes >= 0.37 from every _scene(k)


def _scene(k: int) -> np.ndarray:
    """The scene seen from elsewhere: shifted sideways by k x 37 px and k x 30 % farther."""
    return (np.roll(BASE, 37 * k, axis=1) * (1.0 + 0.3 * k)).astype(np.float32)


def test_candidates_look_alike_and_lie_within_the_drift_of_the_tracked_pose():
    """12 keyframes 0.5 m apart along x, then back to keyframe 0's place (tracked 10 cm off, 10.9 m
    walked since keyframe 0: at a 2 % drift share it may be 24 cm off, plus the 15 cm verification
    reach); min_keyframes_apart 4 leaves keyframes 0-7 to match. Keyframe 0 saw what the camera
    sees and is near: a candidate. Keyframe 5 saw it too, 2.4 m away: a look-alike no drift
    explains. Keyframe 1, 40 cm away, saw something else; keyframe 10, the same view, is too recent."""
    config = LoopClosureConfig(min_keyframes_apart=4, verify_candidates=5, max_drift_share=0.02)
    poses = [yaw_pose((0.5 * k, 0.0, 0.0)) for k in range(12)]
    views = [_scene(k) for k in range(12)]
    views[0] = views[5] = views[10] = UNSEEN
    loops, keyframes = _database(config, views, poses)
    T = yaw_pose((0.1, 0.0, 0.0))
    assert loops.candidates(UNSEEN, T, keyframes, 0.15, 20.0) == [(0, 0.0)]
    metres, degrees = loops.drift_allowance(T)
    assert metres[0] == pytest.approx(0.02 * 10.9 + 0.02) and metres[7] == pytest.approx(0.02 * 7.4 + 0.02)
    assert degrees[0] == pytest.approx(1.0)  # no turn on the way
    assert loops.candidates(_scene(1), T, keyframes, 0.15, 20.0) == []  # keyframe 1's view: it is 40 cm off
    assert loops.candidates(UNSEEN, yaw_pose((0.1, 0.0, 0.0), 30.0), keyframes, 0.15, 20.0) == []  # turned away
    wide = loops.candidates(UNSEEN, T, keyframes, 2.5, 20.0)  # a reach that takes keyframe 5 in
    assert [k for k, _ in wide] == [0, 5]


def test_at_most_verify_candidates_and_none_without_valid_depth():
    config = LoopClosureConfig(min_keyframes_apart=1, verify_candidates=1)
    loops, keyframes = _database(config, [_scene(0)] * 4, [yaw_pose((0.16 * k, 0.0, 0.0)) for k in range(4)])
    assert loops.candidates(_scene(0), yaw_pose(), keyframes, 0.15, 20.0) == [(0, 0.0)]  # of 2 alike and near
    assert loops.candidates(np.zeros((INTR.height, INTR.width), np.float32), yaw_pose(), keyframes, 0.15, 20.0) == []


def test_keyframe_maps_are_its_stored_depth_in_the_world():
    """A keyframe of a wall 2 m ahead, stored at level 1, measured at level 2 from T_key: every
    pixel but the border (no central difference) is valid, every vertex lies on the wall where
    T_key puts it, with the wall's normal; below the store's level there are no maps."""
    T_key = yaw_pose((1.0, 0.5, -0.2), 30.0)
    wall = np.full((INTR.height, INTR.width), 2.0, np.float32)
    config = FusionConfig()
    loops, _ = _database(LoopClosureConfig(store_level=1), [wall], [T_key])
    vertex_w, normal_w = loops.keyframe_maps(0, T_key, INTR, 2, config)
    assert vertex_w.shape == normal_w.shape == (INTR.height // 4, INTR.width // 4, 3)
    valid = np.isfinite(vertex_w).all(axis=-1)
    assert valid[1:-1, 1:-1].all() and not valid[[0, -1]].any() and not valid[:, [0, -1]].any()  # the border has no normal
    assert np.array_equal(valid, np.isfinite(normal_w).all(axis=-1))
    in_camera = (vertex_w[valid] - T_key[:3, 3]) @ T_key[:3, :3]
    np.testing.assert_allclose(in_camera[:, 2], 2.0, atol=1e-4)
    np.testing.assert_allclose(normal_w[valid], np.broadcast_to(-T_key[:3, 2], (valid.sum(), 3)), atol=1e-4)
    assert loops.keyframe_maps(0, T_key, INTR, 0, config) is None  # finer than the store
    assert loops.keyframe_maps(1, T_key, INTR, 2, config) is None  # no such keyframe
