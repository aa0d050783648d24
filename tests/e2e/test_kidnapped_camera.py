"""Kidnapped camera (issue: tracking that holds): a synthetic room is mapped along a 100-degree
arc of a 2 m circle, then the depth goes dark for 8 frames and the camera reappears 70 degrees
back along the arc (2.3 m away), at a place seen earlier, and walks the arc again. The frames in
the dark and after the jump are lost until the keyframes find the camera; after that the poses are
as good as those of a run that never jumped. Both maps, FusionConfig defaults but the depth range."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from vkfusion import FusionConfig, KinectFusion
from vkfusion.config import RelocalisationConfig
from vkfusion.eval.metrics import ate
from vkfusion.synthetic import FailureSpec
from vkfusion.synthetic.sequence import fast_motion_sequence
from vkfusion.synthetic.trajectory import fast_orbit
from vkfusion.tracking.health import rotation_angle_deg

pytestmark = pytest.mark.e2e

MAPPED, DARK, BACK_TO, AGAIN = 100, 8, 30, 30  # frames mapped, dark frames, arc frame resumed at, frames after
CONFIGS = [FusionConfig(depth_max_m=5.0),
           FusionConfig(map="dense", volume_size_m=(5.0, 5.0, 5.0), volume_resolution=(256, 256, 256), depth_max_m=5.0)]


def arc(indices) -> np.ndarray:
    """Poses at 1 degree per arc frame on a 2 m circle about the room's centre, looking at it."""
    indices = list(indices)
    return fast_orbit(max(indices) + 1)[indices]


KIDNAPPED_PATH = list(range(MAPPED)) + [MAPPED - 1] * DARK + list(range(BACK_TO, BACK_TO + AGAIN))
DARK_FRAMES = FailureSpec(start=MAPPED, length=DARK, keep_fraction=0.0, jump_m=0.0, jump_deg=0.0)


@lru_cache(maxsize=None)
def rendered(name: str) -> tuple:
    """(sequence, frames) rendered once per session: "kidnapped" (the arc, the dark frames, the
    arc again from BACK_TO) or "baseline" (the arc up to BACK_TO + AGAIN, no jump)."""
    if name == "kidnapped":
        seq = fast_motion_sequence(arc(KIDNAPPED_PATH), width=320, height=240, seed=5, failure=DARK_FRAMES)
    else:
        seq = fast_motion_sequence(arc(range(BACK_TO + AGAIN)), width=320, height=240, seed=5)
    return seq, tuple(seq)


def _run(name: str, config: FusionConfig, n_frames=None):
    seq, frames = rendered(name)
    fusion = KinectFusion(seq.intrinsics, config)
    results, gt = [], []
    for frame in frames[:n_frames]:
        results.append(fusion.process(frame))
        gt.append(frame.T_world_cam_gt)
    return results, np.asarray(gt), fusion


def _ate(results, gt, frames) -> float:
    est = np.asarray([results[i].T_world_cam for i in frames])
    t = np.arange(len(frames), dtype=float)
    return ate((t, gt[frames]), (t, est))["rmse"]


@pytest.mark.parametrize("config", CONFIGS, ids=["sparse", "dense"])
def test_kidnapped_camera_is_relocalised_from_keyframes(config):
    path = arc(KIDNAPPED_PATH)
    jump = np.linalg.inv(path[MAPPED - 1]) @ path[MAPPED + DARK]
    assert np.linalg.norm(jump[:3, 3]) >= 1.0 and rotation_angle_deg(jump[:3, :3]) >= 45.0  # the jump
    results, gt, fusion = _run("kidnapped", config)
    states = [r.state for r in results]
    assert all(s in ("initialised", "tracked") for s in states[:MAPPED]), states[:MAPPED]
    assert len(fusion.keyframes) >= 5
    first_back = MAPPED + DARK  # the first frame that overlaps the map again
    found = next(i for i in range(MAPPED, len(states)) if results[i].tracked)
    assert states[found] == "relocalised" and found < first_back + 10, states[MAPPED:]
    assert all(not r.tracked for r in results[MAPPED:found])  # reported lost until then
    assert all(s == "tracked" for s in states[found + 1:]), states[found:]
    # ATE of the frames after relocalisation against a run that walked the same arc without a jump
    # (measured: found on frame 108, the first back; sparse 0.097 vs 0.058 cm, dense 0.064 vs 0.047)
    after = list(range(found + 1, len(results)))
    base_results, base_gt, _ = _run("baseline", config)
    base_frames = [BACK_TO + i - first_back for i in after]
    assert _ate(results, gt, after) <= 2.0 * _ate(base_results, base_gt, base_frames)


def test_without_relocalisation_the_kidnapped_camera_stays_lost():
    """The same jump with relocalisation off: re-acquisition from the last good pose alone does not
    find the camera (which is what the keyframes are for), and says so instead of guessing."""
    config = CONFIGS[0].with_(relocalisation=RelocalisationConfig(enabled=False))
    results, _, fusion = _run("kidnapped", config, n_frames=MAPPED + DARK + 10)
    assert fusion.keyframes is None
    assert all(not r.tracked for r in results[MAPPED:]), [r.state for r in results[MAPPED:]]
