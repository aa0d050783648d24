"""Real frames moving fast (issue: real hand-held cameras): a real sequence read with --stride K is
the same camera moving K times faster. FusionConfig defaults throughout.

- The 7-Scenes kitchen (depth only: its colour is not registered) at stride 12 (8.5 cm and 4
  degrees a frame, up to 16 cm and 8 degrees): before the tracking checks it ended ATE 22.3 cm
  with 32 frames lost and 36 reported tracked more than 10 cm off; now every frame is tracked,
  ATE <= 3 cm (README: 2.4 cm), none 10 cm off. At stride 16 (up to 21 cm a frame) none more
  than 10 cm off is reported tracked.
- SUN3D fragment 1 (registered colour, the features' data) at stride 4: every frame tracked, none
  more than 10 cm off its reference poses.

The plausibility thresholds (health.plausible_step_*) were chosen on the kitchen at strides 1-16;
the feature agreement bounds on SUN3D fragments 1 and 2 at strides 1-4; each is checked on the
other and on TUM fr3 and the synthetic sequences (docs/benchmarks.md, "Which data chose the
parameters").
"""
from __future__ import annotations

import numpy as np
import pytest
from data_paths import dataset

from vkfusion import FusionConfig, KinectFusion
from vkfusion.eval.metrics import umeyama_se3
from vkfusion.loaders import open as open_data

pytestmark = [pytest.mark.e2e, pytest.mark.realdata]

OFF_M = 0.10
KITCHEN_STRIDE_12_ATE_M = 0.03


def run(path, stride: int):
    """(results, aligned errors (m) of every frame against the data's poses)."""
    with open_data(path, stride=stride) as loader:
        fusion = KinectFusion(loader.intrinsics, FusionConfig())
        results, gt = [], []
        for frame in loader:
            results.append(fusion.process(frame))
            gt.append(frame.T_world_cam_gt)
    est = np.array([r.T_world_cam[:3, 3] for r in results])
    gt = np.array([T[:3, 3] for T in gt])
    tracked = np.array([r.tracked for r in results])
    A = umeyama_se3(est[tracked], gt[tracked])
    return results, np.linalg.norm(gt - (est @ A[:3, :3].T + A[:3, 3]), axis=1)


def off_and_tracked(results, err) -> list[int]:
    return [r.frame_index for r, e in zip(results, err) if r.state in ("tracked", "initialised") and e > OFF_M]


def test_kitchen_at_stride_12_is_tracked():
    results, err = run(dataset("7scenes-redkitchen"), 12)
    assert all(r.tracked for r in results), [(r.frame_index, r.reason) for r in results if not r.tracked]
    assert float(np.sqrt(np.mean(err ** 2))) <= KITCHEN_STRIDE_12_ATE_M
    assert off_and_tracked(results, err) == []


def test_kitchen_at_stride_16_reports_no_wrong_pose_tracked():
    results, err = run(dataset("7scenes-redkitchen"), 16)
    assert off_and_tracked(results, err) == []


def test_sun3d_at_stride_4_is_tracked_with_its_features():
    results, err = run(dataset("sun3d-studyroom-2x50") / "fragment-1-rgbd-frames", 4)
    assert all(r.tracked for r in results)
    assert err.max() < OFF_M
    assert all(r.feature_inliers >= 100 for r in results[1:])
