"""Fast hand-held motion (issue: tracking that holds), FusionConfig defaults except the depth range
(5 m): Kinect-like depth noise, 0.5 % of pixels missing at random, pixels seen beyond 83 degrees
from their normal mostly dropped, depth measured to 6 m (synthetic.sequence.FAST_MOTION_NOISE).

- A camera circling a 5 x 5 x 3 m room at 3.5 cm and 1 degree per frame (about 1 m/s at 30 fps),
  walls 0.5-4.5 m away, on both maps and on the issue's own configuration (a dense 512^3 box over
  5 m), and at 1.5 degrees (5.2 cm) per frame.
- A walk at 1 m/s on a circle 0.8 m from the walls of that room, facing them, with furniture
  along the walls.
- The orbit and the wall walk shaken as a hand shakes a camera (synthetic.trajectory.hand_shake):
  the constant-velocity prior then misses by >= 1 cm or >= 0.5 degrees on most frames (asserted,
  so these can never again start ICP from the right answer), tracked with the prior on and off.
- A walk at 1 m/s down a low-texture corridor, whose axis the geometry barely constrains.

Each sequence is rendered once per session (`frames_of`).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from vkfusion import FusionConfig, KinectFusion
from vkfusion.eval.metrics import ate
from vkfusion.synthetic.scene import corridor_scene, wall_room_scene
from vkfusion.synthetic.sequence import fast_motion_sequence
from vkfusion.synthetic.trajectory import corridor_walk, fast_orbit, hand_shake, prior_miss, wall_walk

pytestmark = pytest.mark.e2e

SPARSE = FusionConfig(depth_max_m=5.0)
NO_PRIOR = FusionConfig(depth_max_m=5.0, constant_velocity=False)
DEPTH_ONLY = FusionConfig(depth_max_m=5.0, icp_photometric=False)
ATE_BAR_M = 0.005  # the bar, 0.5 cm
PRIOR_MISS_M, PRIOR_MISS_DEG = 0.01, 0.5  # a frame the prior misses: by this much or more
PRIOR_MISS_SHARE = 0.8  # ... on at least this share of the frames (measured 0.97-1.0)


def sequence(name: str):
    if name == "orbit":
        return fast_motion_sequence(fast_orbit(40), width=640, height=480, seed=1)
    if name == "faster-orbit":
        return fast_motion_sequence(fast_orbit(40, step_deg=1.5), width=640, height=480, seed=1)
    if name == "wall-walk":
        return fast_motion_sequence(wall_walk(40, seed=1), width=640, height=480, seed=1, scene=wall_room_scene())
    if name == "shaken-orbit":
        return fast_motion_sequence(hand_shake(fast_orbit(40), seed=1), width=640, height=480, seed=1)
    if name == "shaken-wall-walk":
        return fast_motion_sequence(hand_shake(wall_walk(40, seed=1), seed=2), width=640, height=480, seed=1,
                                    scene=wall_room_scene())
    if name == "corridor":
        return fast_motion_sequence(corridor_walk(40, seed=1), width=640, height=480, seed=1, scene=corridor_scene())
    raise KeyError(name)


@lru_cache(maxsize=None)
def frames_of(name: str) -> tuple:
    """(sequence, its rendered frames): each test sequence is rendered once per session."""
    seq = sequence(name)
    return seq, tuple(seq)


def track(name: str, config: FusionConfig) -> tuple[list, float]:
    """(frame indices lost, ATE RMSE in metres) of a run of sequence `name` with `config`."""
    seq, frames = frames_of(name)
    fusion = KinectFusion(seq.intrinsics, config)
    results, gt = [], []
    for frame in frames:
        results.append(fusion.process(frame))
        gt.append(frame.T_world_cam_gt)
    t = np.arange(len(results), dtype=float)
    rmse = ate((t, np.asarray(gt)), (t, np.asarray([r.T_world_cam for r in results])))["rmse"]
    return [r.frame_index for r in results if not r.tracked], rmse


def steps_m(seq) -> np.ndarray:
    return np.linalg.norm(np.diff(seq.poses[:, :3, 3], axis=0), axis=1)


# The configuration (dense 512^3 over 5 m): on the code the issue was filed against
# (4055807) 39 of these 40 frames were lost, each with an inlier ratio of 0.13-0.10: the model
# raycast from the last pose covered 31 % of the next frame's pixels.
@pytest.mark.parametrize("config", [SPARSE,
                                    FusionConfig(map="dense", volume_size_m=(5.0, 5.0, 5.0),
                                                 volume_resolution=(256, 256, 256), depth_max_m=5.0),
                                    FusionConfig(map="dense", volume_size_m=(5.0, 5.0, 5.0),
                                                 volume_resolution=(512, 512, 512), depth_max_m=5.0)],
                         ids=["sparse", "dense", "dense-512-issue"])
def test_fast_orbit_tracks_every_frame(config):
    step = steps_m(frames_of("orbit")[0])
    assert np.all((step > 0.034) & (step < 0.036))  # the motion under test: 3.5 cm per frame
    lost, rmse = track("orbit", config)
    assert lost == []
    assert rmse <= ATE_BAR_M, rmse  # measured: sparse 0.09 cm, dense 256^3 0.19 cm


def test_faster_orbit_tracks_every_frame():
    assert np.all(steps_m(frames_of("faster-orbit")[0]) > 0.05)  # 5.2 cm per frame, about 1.6 m/s
    lost, rmse = track("faster-orbit", SPARSE)
    assert lost == []
    assert rmse <= ATE_BAR_M, rmse  # measured: 0.09 cm over 60 frames


def test_walk_close_to_the_walls_tracks_every_frame():
    depth = frames_of("wall-walk")[1][20].depth_m
    assert np.median(depth[depth > 0]) < 1.8  # the nearest wall fills the view
    lost, rmse = track("wall-walk", SPARSE)
    assert lost == []
    assert rmse <= ATE_BAR_M, rmse  # measured 2026-12-17: 0.36 cm over 100 frames


def test_corridor_walk_tracks_along_the_corridor():
    lost, rmse = track("corridor", SPARSE)
    assert lost == []
    assert rmse <= ATE_BAR_M, rmse  # measured 2026-12-21: 0.38 cm (every frame degenerate); 0.66 cm with 5 iterations


@pytest.mark.parametrize("config", [SPARSE, NO_PRIOR], ids=["prior", "no-prior"])
@pytest.mark.parametrize("name", ["shaken-orbit", "shaken-wall-walk"])
def test_shaken_motion_the_prior_cannot_predict(name, config):
    seq, _ = frames_of(name)
    miss_m, miss_deg = prior_miss(seq.poses)
    missed = (miss_m >= PRIOR_MISS_M) | (miss_deg >= PRIOR_MISS_DEG)
    assert missed.mean() >= PRIOR_MISS_SHARE, (miss_m, miss_deg)
    lost, rmse = track(name, config)
    assert lost == []
    assert rmse <= ATE_BAR_M, rmse  # measured 2026-12-21, shaken wall walk: 0.01 cm (prior), 0.06 cm (none)


def test_depth_alone_slides_along_the_wall():
    """Without the photometric term the shaken wall walk slides: facing a wall 0.8 m away, the wall
    and floor leave one direction with 0.1-0.25 % of the strongest's information (measured: 5.22 cm
    with the prior, 8.68 cm without; 0.01 and 0.06 cm with the term)."""
    lost, rmse = track("shaken-wall-walk", DEPTH_ONLY)
    assert lost == [] and rmse > 2 * ATE_BAR_M, rmse


def test_a_slide_along_a_wall_is_reported():
    """Depth alone, the shaken wall walk slides (test_depth_alone_slides_along_the_wall): every frame
    more than 3 cm from the truth is reported degenerate, with the direction it slid along among its
    weak directions; the frames before the slide are tracked plainly."""
    seq, frames = frames_of("shaken-wall-walk")
    fusion = KinectFusion(seq.intrinsics, DEPTH_ONLY)
    G0 = np.linalg.inv(frames[0].T_world_cam_gt)
    off, states = [], []
    for frame in frames:
        r = fusion.process(frame)
        e = r.T_world_cam[:3, 3] - (G0 @ frame.T_world_cam_gt)[:3, 3]
        states.append(r.state)
        if np.linalg.norm(e) > 0.03:
            off.append(frame.index)
            assert r.state == "degenerate", (frame.index, r.state, np.linalg.norm(e))
            slid = np.concatenate([np.zeros(3), e / np.linalg.norm(e)])  # a translation along the error
            assert np.max(np.abs(r.weak_directions @ slid)) > 0.5, r.weak_directions
    assert len(off) >= 5, off  # measured: frames 32-39, 4.9-20.8 cm off
    assert "degenerate" not in states[:25], states  # measured: degenerate from frame 31 on


def test_one_icp_iteration_passes_the_plain_orbit_and_fails_the_shaken_one():
    """The shaken orbit is hard where the plain one is not: with one ICP iteration in all (a change
    that breaks tracking under motion the prior cannot predict), the plain orbit still passes (its
    prior is exact: 0.23 cm, none lost) while the shaken one does not (1 lost, 0.83 cm)."""
    one = FusionConfig(depth_max_m=5.0, icp_iterations=(0, 0, 1))
    lost, rmse = track("orbit", one)
    assert lost == [] and rmse <= ATE_BAR_M, (lost, rmse)
    lost, rmse = track("shaken-orbit", one)
    assert lost != [] or rmse > ATE_BAR_M, (lost, rmse)
