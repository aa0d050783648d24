"""Tracking end to end: synthetic failure and re-acquisition; 7-Scenes accuracy (issue: tracking)."""
from __future__ import annotations

import numpy as np
import pytest
from data_paths import dataset

from vkfusion import FusionConfig, Intrinsics, KinectFusion
from vkfusion.eval.scene_volume import room_volume_in_first_camera
from vkfusion.eval.metrics import ate
from vkfusion.loaders import SevenScenesLoader, SyntheticLoader
from vkfusion.synthetic import FailureSpec

pytestmark = pytest.mark.e2e


def _run(loader, config):
    fusion = KinectFusion(loader.intrinsics, config)
    results, gt = [], []
    for frame in loader:
        results.append(fusion.process(frame))
        gt.append(frame.T_world_cam_gt)
    return results, np.asarray(gt)


def _ate(results, gt, mask=None) -> float:
    est = np.asarray([r.T_world_cam for r in results])
    mask = np.ones(len(est), bool) if mask is None else mask
    t = np.arange(len(est), dtype=float)[mask]
    return ate((t, gt[mask]), (t, est[mask]))["rmse"]


def _synthetic(failure=None):
    loader = SyntheticLoader(n_frames=60, width=320, height=240, seed=4, failure=failure)
    return loader, room_volume_in_first_camera(loader.sequence, resolution=256)


FILTER_LEVELS = [({}, 1), ({"icp_iterations": (10, 5, 4)}, 0), ({"prediction_level": 0}, 0),
                 ({"icp_iterations": (0, 0, 4), "prediction_level": 2}, 2),
                 ({"tracking": "frame", "icp_iterations": (0, 0, 4), "prediction_level": 1}, 1)]


@pytest.mark.parametrize("changes,level", FILTER_LEVELS)
def test_bilateral_filter_runs_at_the_finest_level_tracking_reads(changes, level):
    """Integration reads the raw depth, so the filtered pyramid starts at the finest level that ICP
    or the prediction (its depth hint, or frame-to-frame's previous maps) reads: 640 x 480 with
    the defaults (ICP at levels 1 and 2, prediction at 2) filters at 320 x 240."""
    fusion = KinectFusion(Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5), FusionConfig().with_(**changes))
    assert fusion._measure.filter_level == level


def test_tracking_failure_is_reported_and_reacquired():
    clean, clean_gt = _run(*_synthetic())
    assert all(r.tracked for r in clean)
    for r in clean[1:]:  # each ICP health figure lands in its own field
        assert isinstance(r.inliers, int) and r.inliers > 300 and 0.0 < r.inlier_ratio <= 1.0
        assert 1 <= r.icp_iterations <= sum(FusionConfig().icp_iterations)
        assert 0.0 < r.rms_residual_m < 0.03 and r.condition_number >= 1.0
    failure = FailureSpec(start=25, length=8, keep_fraction=0.05, jump_m=0.15, jump_deg=10.0)
    results, gt = _run(*_synthetic(failure))
    assert len(results) == 60  # the run went on
    states = [r.state for r in results]
    lost = [i for i, s in enumerate(states) if s == "lost"]
    assert lost and set(lost) <= set(range(25, 33 + 3)) and len(lost) >= 6, states  # the burst is reported
    assert all(r.reason for r in results if r.state == "lost")
    reacquired = states.index("reacquired")
    assert reacquired <= 33 + 3 and all(s == "tracked" for s in states[reacquired + 1:]), states
    for r in results:
        assert np.all(np.isfinite(r.T_world_cam))
        R = r.T_world_cam[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-6)  # always a rigid pose
    tracked = np.array([r.tracked for r in results])
    clean_ate, failure_ate = _ate(clean, clean_gt), _ate(results, gt, tracked)
    # Sub-millimetre ATEs on 60 frames: over seeds 0-4 the ratio is 1.9-2.65 since the raycast
    # predicts partially observed surface too (1.5-1.9 before, when those pixels had no prediction).
    assert failure_ate <= 3.0 * clean_ate, (failure_ate, clean_ate)


KITCHEN_ATE_BAR_M = 0.025  # what docs/benchmarks.md reports for the kitchen with defaults


@pytest.mark.realdata
@pytest.mark.slow
def test_7scenes_redkitchen_defaults_within_2_5cm(output_dir):
    """All 1000 frames with FusionConfig defaults (the sparse map: nothing fitted to the scene): no
    frame lost, ATE <= 2.5 cm. The kitchen is a tuning sequence (the ICP noise weights were chosen
    on it; docs/benchmarks.md says which sequences chose parameters and which check them). The
    comparison with frame-to-frame tracking is tools/drift_plot.py's (docs/benchmarks.md,
    "Frame-to-model against frame-to-frame tracking"): over the first 300 frames frame-to-model
    wins (2.15 against 2.43 cm, measured 2026-12-22) but not over every prefix (200 frames: 2.12
    against 1.87 cm), so the suite does not repeat it."""
    model, gt = _run(SevenScenesLoader(dataset("7scenes-redkitchen")), FusionConfig())
    assert all(r.tracked for r in model), [r.frame_index for r in model if not r.tracked]  # no frame lost
    model_ate = _ate(model, gt)
    (output_dir / "ate.txt").write_text(f"frame-to-model {model_ate * 100:.2f} cm over 1000 frames\n")
    assert model_ate <= KITCHEN_ATE_BAR_M, model_ate
