"""Real hand-held cameras (issue: fast rotation tracked, no jump reported "tracked"), on synthetic
sequences made hard on purpose (320 x 240, Kinect-like depth noise, textured room, depth to 5 m):

- a sudden turn no motion prior predicts (synthetic.trajectory.sudden_turn: 7 degrees a frame
  more for 4 frames, then back; the prior misses by up to 14 degrees, 50 cm at the walls): with
  the features ICP starts where the camera is and every frame is tracked within 1 cm; without
  them, colour and depth alone do not track it within 1 cm (the case is hard), and depth only
  may lose frames, but reports none more than 10 cm off tracked;
- an ICP that jumps (its result moved 10 cm across the path on one frame, a step of 10.5 cm
  where the camera moves 3.4 cm, within the 15 cm health limit, as TUM fr1's 9.6 cm step): the
  jump is never taken, with features (the fit disagrees) or without (a step beyond the recent
  motion that a second start does not confirm);
- colour that disagrees with geometry (synthetic.lighting: a light carried with the camera, an
  exposure step): ATE with the photometric term on is at most 1.1 x ATE with it off.

Each sequence is rendered once per session (`frames_of`).
"""
from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from vkfusion import FusionConfig, KinectFusion
from vkfusion.config import FeatureConfig
from vkfusion.eval.metrics import ate
from vkfusion.synthetic.lighting import CameraLight, ExposureChange
from vkfusion.synthetic.sequence import fast_motion_sequence
from vkfusion.synthetic.trajectory import fast_orbit, prior_miss, sudden_turn

pytestmark = pytest.mark.e2e

FRAMES, TURN_START, TURN_FRAMES, TURN_DEG = 36, 12, 4, 7.0
DEFAULTS = FusionConfig(depth_max_m=5.0)
DEPTH_ONLY = FusionConfig(depth_max_m=5.0, icp_photometric=False, features=FeatureConfig(enabled=False))
OFF_M = 0.10  # no frame this far off may be reported tracked
JUMP_M, JUMP_FRAME = 0.10, 20


def sequence(name: str):
    if name == "turn":
        poses = sudden_turn(fast_orbit(FRAMES, seed=2), TURN_START, TURN_FRAMES, TURN_DEG)
        return fast_motion_sequence(poses, width=320, height=240, seed=2)
    if name == "orbit":
        return fast_motion_sequence(fast_orbit(FRAMES, seed=3), width=320, height=240, seed=3)
    if name == "lit":
        return fast_motion_sequence(fast_orbit(FRAMES, seed=3), width=320, height=240, seed=3, light=CameraLight())
    if name == "exposure":
        return fast_motion_sequence(fast_orbit(FRAMES, seed=3), width=320, height=240, seed=3,
                                    exposure=ExposureChange(start=FRAMES // 3))
    raise KeyError(name)


@lru_cache(maxsize=None)
def frames_of(name: str) -> tuple:
    seq = sequence(name)
    return seq, tuple(seq)


def errors_m(results, frames) -> np.ndarray:
    """Each frame's distance from the truth, the first camera anchored (the run's world)."""
    G0 = frames[0].T_world_cam_gt
    return np.array([np.linalg.norm((np.linalg.inv(G0) @ f.T_world_cam_gt)[:3, 3] - r.T_world_cam[:3, 3])
                     for r, f in zip(results, frames)])


def run(name: str, config: FusionConfig, patch=None):
    seq, frames = frames_of(name)
    fusion = KinectFusion(seq.intrinsics, config)
    if patch is not None:
        patch(fusion)
    results = [fusion.process(f) for f in frames]
    return results, frames


def reported_tracked_off(results, frames) -> list[int]:
    err = errors_m(results, frames)
    return [r.frame_index for r, e in zip(results, err) if r.state == "tracked" and e > OFF_M]


def ate_m(results, frames) -> float:
    t = np.arange(len(frames), dtype=float)
    gt = np.asarray([f.T_world_cam_gt for f in frames])
    return ate((t, gt), (t, np.asarray([r.T_world_cam for r in results])))["rmse"]


def test_the_turn_is_one_the_prior_cannot_predict():
    seq, _ = frames_of("turn")
    _, miss_deg = prior_miss(seq.poses)
    assert miss_deg.max() >= 1.9 * TURN_DEG  # where the turn reverses
    without_features, frames = run("turn", dataclasses.replace(DEFAULTS, features=FeatureConfig(enabled=False)))
    assert errors_m(without_features, frames).max() > 0.01 or not all(r.tracked for r in without_features)


def test_features_track_the_sudden_turn():
    results, frames = run("turn", DEFAULTS)
    assert all(r.tracked for r in results), [(r.frame_index, r.reason) for r in results if not r.tracked]
    assert errors_m(results, frames).max() < 0.01
    turned = [r for r in results if TURN_START <= r.frame_index < TURN_START + 2 * TURN_FRAMES]
    assert all(r.feature_inliers >= FeatureConfig().min_inliers for r in turned)
    assert any(r.feature_disagreement_m < 0.01 for r in turned)


def test_depth_only_never_reports_a_wrong_pose_tracked_through_the_turn():
    results, frames = run("turn", DEPTH_ONLY)
    assert reported_tracked_off(results, frames) == []


def jump_once(frame_index: int):
    """Moves ICP's first result on frame `frame_index` by JUMP_M along the camera's y axis (down,
    across the orbit's path)."""
    def patch(fusion):
        track, jumped = fusion.tracker._track, []

        def jumping(*args, **kwargs):
            res = track(*args, **kwargs)
            if fusion.tracker._good_index == frame_index - 1 and not jumped:
                jumped.append(True)
                T = res.T_world_cam.copy()
                T[:3, 3] += T[:3, 1] * JUMP_M
                res = dataclasses.replace(res, T_world_cam=T)
            return res

        fusion.tracker._track = jumping
    return patch


@pytest.mark.parametrize("config", [DEFAULTS, DEPTH_ONLY], ids=["features", "depth-only"])
def test_a_jump_is_never_reported_tracked(config):
    results, frames = run("orbit", config, jump_once(JUMP_FRAME))
    jumped = results[JUMP_FRAME]
    assert jumped.doubt is not None and jumped.icp_starts >= 2, jumped
    assert reported_tracked_off(results, frames) == []
    err = errors_m(results, frames)
    assert max(e for r, e in zip(results, err) if r.tracked) < 0.02  # the second start's pose, or the frame lost


@pytest.mark.parametrize("name", ["lit", "exposure"])
def test_colour_that_disagrees_with_geometry_does_not_hurt(name):
    on, frames = run(name, FusionConfig(depth_max_m=5.0))
    off, _ = run(name, FusionConfig(depth_max_m=5.0, icp_photometric=False))
    assert all(r.tracked for r in on) and all(r.tracked for r in off)
    assert ate_m(on, frames) <= 1.1 * ate_m(off, frames), (ate_m(on, frames), ate_m(off, frames))
    assert any(r.photometric_pixels > 0 for r in on[1:])
