"""Loop closure (vkfusion.tracking.loop_closure): a walk round a room whose tracking drifts comes
back to where it began; the revisit is found among the keyframes, the pose graph is optimised with
GTSAM and the map is re-fused at the corrected poses.

The drift is made, not hoped for: the synthetic room tracks to a millimetre, so every tracked pose
is turned by DRIFT_DEG about the camera's vertical axis after ICP (as a miscalibrated sensor turns
it), and tracking is frame-to-frame with the previous frame as the photometric reference, which
keep that turn (frame-to-model, or a reference kept for longer, pulls it back): 18 degrees over the
circle, about 60 cm at its end. Each sequence is rendered once per session.
"""
from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from vkfusion import FusionConfig, KinectFusion
from vkfusion.config import LoopClosureConfig
from vkfusion.eval.metrics import ate
from vkfusion.se3 import exp_se3
from vkfusion.synthetic.sequence import fast_motion_sequence
from vkfusion.synthetic.trajectory import fast_orbit

pytestmark = pytest.mark.e2e

FRAMES, STEP_DEG, DRIFT_DEG = 200, 2.0, 0.1  # 180 frames are the circle, 20 go round again
CONFIG = FusionConfig(depth_max_m=5.0, voxel_size_m=0.02, tracking="frame", icp_photometric_reference_max_m=0.0,
                      icp_photometric_reference_max_deg=0.0)


@lru_cache(maxsize=None)
def orbit():
    seq = fast_motion_sequence(fast_orbit(FRAMES, step_deg=STEP_DEG), width=320, height=240, seed=3)
    return seq, tuple(seq)


def drifting(fusion: KinectFusion) -> KinectFusion:
    """Turns every frame tracking estimates by DRIFT_DEG about its camera's y axis."""
    estimate, turn = fusion.tracker.estimate, exp_se3(np.array([0.0, np.radians(DRIFT_DEG), 0.0, 0.0, 0.0, 0.0]))

    def biased(*args, **kwargs):
        est = estimate(*args, **kwargs)
        if est.reason is None:
            est.icp = dataclasses.replace(est.icp, T_world_cam=est.icp.T_world_cam @ turn)
        return est

    fusion.tracker.estimate = biased
    return fusion


def run(config: FusionConfig):
    seq, frames = orbit()
    fusion = drifting(KinectFusion(seq.intrinsics, config))
    results = [fusion.process(f) for f in frames]
    t = np.arange(len(frames), dtype=float)
    gt = np.asarray([f.T_world_cam_gt for f in frames])
    est = np.asarray([T for _, T in fusion.trajectory])
    end_error_m = np.linalg.norm((np.linalg.inv(gt[0]) @ gt[-1])[:3, 3] - est[-1][:3, 3])
    return fusion, results, ate((t, gt), (t, est))["rmse"], end_error_m


def mesh_error_m(fusion: KinectFusion) -> float:
    """Median distance of the mesh's vertices from the room's true surface (metres)."""
    seq, frames = orbit()
    mesh = fusion.extract_mesh()
    G0 = frames[0].T_world_cam_gt
    v = np.asarray(mesh.vertices) @ G0[:3, :3].T + G0[:3, 3]
    return float(np.median(seq.scene.distance_to_surface(v)))


@pytest.fixture(scope="module")
def without_loops():
    return run(CONFIG.with_(loop_closure=LoopClosureConfig(enabled=False)))


@pytest.fixture(scope="module")
def with_loops():
    return run(CONFIG)


def test_the_drift_is_large_without_loop_closure(without_loops):
    fusion, results, rmse, end = without_loops
    assert fusion.loops_closed == [] and all(r.tracked for r in results)
    assert end > 0.3 and rmse > 0.1, (end, rmse)


def test_the_loop_closes_and_the_trajectory_comes_back(with_loops, without_loops):
    fusion, results, rmse, end = with_loops
    assert all(r.tracked for r in results)
    loops = fusion.loops_closed
    assert len(loops) >= 1, "no loop was closed"
    first = loops[0]
    assert first.frame_index >= 170 and first.matched_keyframe < 10  # the revisit of the start
    assert first.correction_m > 0.2 and first.refused_frames >= 170
    assert end < 0.1, end  # the end of the walk, where the loop was closed (measured 2.6 cm)
    print(f"ATE: {rmse * 100:.1f} cm closed, {without_loops[2] * 100:.1f} cm drifted")
    assert rmse < 0.5 * without_loops[2], (rmse, without_loops[2])


def test_the_refused_map_has_no_doubled_walls(with_loops, without_loops):
    """After the loop the mesh lies on the room's surface again: the re-fused map, not one with the
    start's walls and the drifted walk's walls both in it."""
    closed, drifted = mesh_error_m(with_loops[0]), mesh_error_m(without_loops[0])
    print(f"mesh median error: {closed * 1000:.1f} mm closed, {drifted * 1000:.1f} mm drifted")
    assert closed < 0.6 * drifted, (closed, drifted)  # measured 50 vs 107 mm


def test_frames_fused_at_known_poses_are_kept_but_make_no_keyframes():
    """Known poses come with no ICP, so no odometry edge information: a walk fused at its true
    poses (turning a keyframe's 10 degrees every 5 frames) keeps every frame for re-fusion and
    makes no keyframe; tracked from there, the next frame is the first node."""
    seq = fast_motion_sequence(fast_orbit(24, step_deg=STEP_DEG), width=160, height=120, seed=3)
    frames = list(seq)
    fusion = KinectFusion(seq.intrinsics, CONFIG)
    results = [fusion.process(f, f.T_world_cam_gt) for f in frames[:-1]]
    assert all(r.state == "known" for r in results)
    assert len(fusion.tracker.keyframes) == 0 and len(fusion.loop_closure.graph) == 0
    last = fusion.process(frames[-1])
    assert last.state == "tracked" and len(fusion.loop_closure.graph) == 1


def test_a_loaded_map_is_not_re_fused(tmp_path):
    """Loop closure re-fuses the map from the frames it kept; the frames behind a loaded map were
    not kept, so after load_map there is no loop closure (a loop would empty the loaded map)."""
    seq = fast_motion_sequence(fast_orbit(6, step_deg=STEP_DEG), width=160, height=120, seed=3)
    frames = list(seq)
    first = KinectFusion(seq.intrinsics, CONFIG)
    for f in frames[:3]:
        first.process(f)
    first.save_map(tmp_path / "map.npz")
    rest = KinectFusion(seq.intrinsics, CONFIG)
    assert rest.loop_closure is not None
    rest.load_map(tmp_path / "map.npz")
    assert rest.loop_closure is None and rest.loops_closed == []
    for f in frames[3:]:
        rest.process(f)
    assert rest.loops_closed == [] and rest.volume.bounds_m() is not None
