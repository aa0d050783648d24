"""The recent motion (vkfusion.tracking.motion) and the tracker's checks of a step
(vkfusion.tracking.tracker): which ICP starts are tried, when a result is taken, doubted or lost.
The tracker runs against a scripted ICP (no GPU): started within BASIN_M of the true pose it
converges there, started farther it settles in a wrong minimum FALSE_M beside its start, as
projective ICP does when a turn moves the image farther than its association reaches."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.config import FeatureConfig, FusionConfig, HealthThresholds
from vkfusion.icp import IcpResult
from vkfusion.tracking.features import FeaturePose
from vkfusion.tracking.motion import RecentMotion, constrained_distance, pose_distance
from vkfusion.tracking.tracker import Tracker

BASIN_M, FALSE_M = 0.05, 0.12


def translation(x: float, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def result(T: np.ndarray, ratio: float = 0.6, weak=np.zeros((0, 6))) -> IcpResult:
    return IcpResult(T_world_cam=T, inliers=int(10000 * ratio), inlier_ratio=ratio, rms_residual_m=0.004,
                     condition_number=10.0, update_norm=1e-5, iterations=5, singular=False, stage_ms=1.0,
                     weak_directions=weak, length_scale_m=1.5, centre_w=T[:3, 3].copy())


class ScriptedTracker(Tracker):
    """A Tracker whose ICP converges to `truth` from within BASIN_M (inlier ratio `ratio`), else to
    a wrong pose FALSE_M along +y of where it started (ratio `false_ratio`); it records its starts."""

    def __init__(self, config=FusionConfig(), features=None):
        super().__init__(config, None, lambda: ([], []), None, (None, None), lambda t, T: 0.0, None, None, features)
        self.truth, self.ratio, self.false_ratio, self.starts = np.eye(4), 0.6, 0.6, []

    def _track(self, wide, T_init=None, model=None, T_model=None):
        T_init = self.prior() if T_init is None else T_init
        self.starts.append((T_init.copy(), wide))
        if np.linalg.norm(T_init[:3, 3] - self.truth[:3, 3]) <= BASIN_M * (2.0 if wide else 1.0):
            return result(self.truth.copy(), self.ratio)
        return result(T_init @ translation(0.0, FALSE_M), self.false_ratio)


def walk(tracker: ScriptedTracker, frames: int, step_m: float = 0.01) -> None:
    """`frames` tracked frames moving step_m a frame along +x from the origin, at 30 Hz."""
    for i in range(frames):
        tracker.accept(translation(step_m * i), "tracked" if i else "initialised", 0.6, i, i / 30.0)


def fit_at(T: np.ndarray, inliers: int = 300) -> FeaturePose:
    return FeaturePose(T, inliers + 50, inliers)


# -- the recent motion ---------------------------------------------------------------------------

def test_plausible_steps_follow_the_recent_motion():
    h = HealthThresholds()
    motion = RecentMotion(h)
    assert motion.plausible_step() == (h.plausible_step_floor_m, h.plausible_step_floor_deg)
    motion.add(0.0, 0.02, 0.5, 0.6)
    motion.add(0.5, 0.01, 2.0, 0.5)
    m, deg = motion.plausible_step()
    assert m == pytest.approx(h.plausible_step_factor * 0.02 + h.plausible_step_floor_m)
    assert deg == pytest.approx(h.plausible_step_factor * 2.0 + h.plausible_step_floor_deg)
    motion.add(1.2, 0.005, 0.1, 0.55)  # the first step is now older than the window
    assert motion.plausible_step()[0] == pytest.approx(h.plausible_step_factor * 0.01 + h.plausible_step_floor_m)
    assert motion.inlier_ratio == pytest.approx(0.55)


def test_a_doubt_needs_something_to_measure_by():
    motion = RecentMotion(HealthThresholds())
    far = translation(1.0)
    assert motion.doubt(np.eye(4), far, 0.01, 1) is None  # no ratio, no step known yet
    motion.add(0.0, None, None, 0.6)
    assert motion.doubt(np.eye(4), far, 0.6, 1) is None  # still no step
    assert motion.doubt(np.eye(4), far, 0.4, 1).kind == "inliers"  # 0.4 < 0.7 x 0.6
    motion.add(0.03, 0.01, 0.3, 0.6)
    limit = 2.0 * 0.01 + 0.01
    assert motion.doubt(np.eye(4), translation(0.9 * limit), 0.6, 1) is None
    assert motion.doubt(np.eye(4), translation(1.1 * limit), 0.6, 1).kind == "step"
    assert motion.doubt(np.eye(4), translation(1.1 * limit), 0.6, 2) is None  # over two source frames


def test_constrained_distance_ignores_the_weak_directions():
    """Two results apart along a corridor's axis (x, a weak direction of the first) agree; apart
    across it they do not."""
    weak = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    a = result(np.eye(4), weak=weak)
    assert constrained_distance(a, translation(0.05))[0] < 1e-9
    assert constrained_distance(a, translation(0.0, 0.05))[0] == pytest.approx(0.05)
    m, deg = constrained_distance(result(np.eye(4)), translation(0.03, 0.04))
    assert (m, deg) == pytest.approx((0.05, 0.0), abs=1e-9)


# -- the tracker's checks ------------------------------------------------------------------------

def test_a_step_the_prior_predicts_is_taken_from_the_first_start():
    t = ScriptedTracker()
    walk(t, 5)
    t.truth = translation(0.05)
    est = t.estimate(5, np.zeros((1, 1)), {})
    assert est.state == "tracked" and est.starts == 1 and est.doubt is None
    np.testing.assert_allclose(est.icp.T_world_cam, t.truth)


def test_without_features_a_jump_needs_a_second_start_to_confirm_it():
    """The camera stops dead after moving 1 cm a frame: the prior lands 1 cm ahead, ICP converges
    back... but a scripted wrong minimum 12 cm beside its start is a step beyond the recent motion:
    the re-acquisition from the last good pose ends elsewhere, so the frame is lost, not tracked."""
    t = ScriptedTracker()
    walk(t, 5)
    t.truth = translation(0.04 + 0.1)  # 10 cm beyond the prior: outside ICP's basin
    est = t.estimate(5, np.zeros((1, 1)), {})
    assert est.state == "lost" and "beyond the recent motion" in est.reason and est.starts == 2
    assert t.starts[1][1]  # the second start is a wide re-acquisition from the last good pose
    np.testing.assert_allclose(t.starts[1][0], translation(0.04))


def test_without_features_a_real_jump_that_two_starts_agree_on_is_tracked():
    """A 5 cm step after steps of 1 cm (beyond the plausible 3 cm): ICP from the prior and the
    re-acquisition from the last good pose end at the same pose, so the step stands."""
    t = ScriptedTracker()
    walk(t, 5)
    t.truth = translation(0.04 + 0.05)
    est = t.estimate(5, np.zeros((1, 1)), {})
    assert est.state == "tracked" and est.starts == 2 and "beyond the recent motion" in est.doubt
    np.testing.assert_allclose(est.icp.T_world_cam, t.truth)


def test_a_fallen_inlier_ratio_stands_when_the_second_start_finds_nothing_else():
    """Half the recent inlier ratio is doubted; the re-acquisition from the last good pose fails
    its own floor (half the recent ratio), so nothing contradicts the first result: tracked."""
    t = ScriptedTracker()
    walk(t, 5)
    t.truth, t.ratio = translation(0.05), 0.25
    est = t.estimate(5, np.zeros((1, 1)), {})
    assert est.state == "tracked" and est.starts == 2 and "inlier ratio" in est.doubt


def test_features_that_disagree_with_the_prior_start_icp():
    """A turn the prior misses by 10 cm: the feature fit is where the camera is, ICP starts there
    and ends there; the frame is tracked with the prior never tried."""
    t = ScriptedTracker(features=object())
    walk(t, 5)
    t.truth = translation(0.14)
    t._feature_fit = lambda features: fit_at(t.truth @ translation(0.005))
    est = t.estimate(5, np.zeros((1, 1)), {}, features=object())
    assert est.state == "tracked" and est.starts == 1
    np.testing.assert_allclose(t.starts[0][0], t.truth @ translation(0.005))
    assert est.feature_disagreement[0] == pytest.approx(0.005)


def test_icp_that_disagrees_with_the_features_is_not_tracked():
    """ICP slides (a wrong minimum from every start) while the features hold: lost, the reason
    says so, and the pose is not taken."""
    t = ScriptedTracker(features=object())
    walk(t, 5)
    t.truth = translation(0.5)  # nothing ICP can reach: every start ends 12 cm beside itself
    t._feature_fit = lambda features: fit_at(translation(0.05))
    est = t.estimate(5, np.zeros((1, 1)), {}, features=object())
    assert est.state == "lost" and "disagree" in est.reason and est.starts == 2


def test_a_weak_feature_fit_is_given_wider_bounds():
    c = FeatureConfig()
    t = ScriptedTracker(features=object())
    icp = result(translation(0.07))
    assert t._feature_doubt(icp, fit_at(np.eye(4), inliers=c.agreement_inliers)) is not None
    assert t._feature_doubt(icp, fit_at(np.eye(4), inliers=c.agreement_inliers // 4)) is None  # 10 cm bound
    assert t._feature_doubt(result(translation(0.11)), fit_at(np.eye(4), inliers=c.agreement_inliers // 4))


def test_steps_are_measured_per_source_frame():
    """A run read with --stride 12: steps of 20 cm cover 12 source frames each, 1.7 cm a frame,
    so they are neither beyond the recent motion nor a "translation jump" (15 cm a frame)."""
    t = ScriptedTracker()
    for i in range(5):
        t.accept(translation(0.2 * i), "tracked" if i else "initialised", 0.6, 12 * i, 12 * i / 30.0)
    assert t.motion.plausible_step()[0] == pytest.approx(2 * 0.2 / 12 + 0.01)
    t.truth = translation(1.0)
    est = t.estimate(60, np.zeros((1, 1)), {})
    assert est.state == "tracked" and est.starts == 1, est.reason
    np.testing.assert_allclose(est.icp.T_world_cam, t.truth)
