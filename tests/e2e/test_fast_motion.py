"""Fast hand-held motion (issue: tracking that holds): a camera circling a 5 x 5 x 3 m room at
3.5 cm and 1 degree per frame (about 1 m/s at 30 fps), walls 0.5-4.5 m away, Kinect-like depth
noise, 0.5 % of pixels missing at random, pixels seen beyond 83 degrees from their normal mostly
dropped, depth measured to 6 m; FusionConfig defaults except the depth range (5 m), both maps."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import FusionConfig, KinectFusion
from vkfusion.eval.metrics import ate
from vkfusion.synthetic.sequence import fast_motion_sequence
from vkfusion.synthetic.trajectory import fast_orbit

pytestmark = pytest.mark.e2e

@pytest.mark.parametrize("config", [FusionConfig(depth_max_m=5.0),
                                    FusionConfig(map="dense", volume_size_m=(5.0, 5.0, 5.0),
                                                 volume_resolution=(256, 256, 256), depth_max_m=5.0)],
                         ids=["sparse", "dense"])
def test_fast_orbit_tracks_every_frame(config):
    seq = fast_motion_sequence(fast_orbit(40), width=640, height=480, seed=1)
    step = np.linalg.norm(np.diff(seq.poses[:, :3, 3], axis=0), axis=1)
    assert np.all((step > 0.034) & (step < 0.036))  # the motion under test: 3.5 cm per frame
    fusion = KinectFusion(seq.intrinsics, config)
    results, gt = [], []
    for frame in seq:
        results.append(fusion.process(frame))
        gt.append(frame.T_world_cam_gt)
    assert [r.frame_index for r in results if not r.tracked] == []
    t = np.arange(len(results), dtype=float)
    rmse = ate((t, np.asarray(gt)), (t, np.asarray([r.T_world_cam for r in results])))["rmse"]
    assert rmse <= 0.005, rmse  # the bar, 0.5 cm (measured: sparse 0.09 cm, dense 256³ 0.19 cm)
