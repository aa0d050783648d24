"""LoopClosure.is_plausible: a verified match may correct only what tracking could have drifted
since the matched keyframe (LoopClosureConfig.max_drift_share of the path walked and turned)."""
from __future__ import annotations

import numpy as np

from vkfusion.camera import Intrinsics
from vkfusion.config import LoopClosureConfig
from vkfusion.icp import exp_se3
from vkfusion.tracking.loop_closure import LoopClosure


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
