"""Sparse features (vkfusion.tracking.features): ORB keypoints lifted with the depth, the RANSAC PnP
fit refined on the live depth, against the synthetic room's true poses."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from vkfusion import Intrinsics
from vkfusion.config import FeatureConfig
from vkfusion.frame import Frame
from vkfusion.se3 import exp_se3, inverse
from vkfusion.synthetic.sequence import fast_motion_sequence
from vkfusion.synthetic.trajectory import fast_orbit
from vkfusion.tracking.features import FeatureMatcher, depth_at, refine
from vkfusion.tracking.motion import pose_distance

DEPTH_RANGE = (0.2, 5.0)
TURN = exp_se3(np.array([0.02, np.radians(5.0), 0.01, 0.03, -0.01, 0.02]))  # 5 deg and 4 cm: the prior's miss


@lru_cache(maxsize=None)
def two_views():
    """Two 640 x 480 views of the textured synthetic room, 5 degrees and 4 cm apart, with Kinect-like
    depth noise: (sequence, frame 0, frame 1)."""
    T0 = fast_orbit(1, seed=1)[0]
    seq = fast_motion_sequence(np.stack([T0, T0 @ TURN]), width=640, height=480, seed=2)
    return seq, seq.as_frame(0), seq.as_frame(1)


def test_a_turn_the_prior_misses_is_found_by_the_features():
    seq, f0, f1 = two_views()
    matcher = FeatureMatcher(seq.intrinsics, FeatureConfig(), DEPTH_RANGE)
    ref, live = matcher.detect(f0.color, f0), matcher.detect(f1.color, f1)
    assert len(ref) > 200 and np.isfinite(ref.points_cam[:, 0]).mean() > 0.5  # many lie on object edges
    fit = matcher.pose(live, ref, f0.T_world_cam_gt)
    assert fit is not None and fit.inliers >= 100 and fit.inliers <= fit.matches
    m, deg = pose_distance(fit.T_world_cam, f1.T_world_cam_gt)
    assert m < 0.01 and deg < 0.3, (m, deg)
    assert fit.ms > 0.0


def test_a_negative_focal_length_gives_the_same_pose():
    """ICL-NUIM's convention (fy < 0, its y axis up): the image flipped upside down with fy -> -fy,
    cy -> H - 1 - cy shows the same camera; the fit must not care."""
    seq, f0, f1 = two_views()
    k = seq.intrinsics
    flipped = Intrinsics(k.width, k.height, k.fx, -k.fy, k.cx, k.height - 1 - k.cy)

    def flip(f: Frame) -> Frame:
        return Frame(f.index, f.timestamp_s, np.ascontiguousarray(f.depth_m[::-1]), np.ascontiguousarray(f.color[::-1]),
                     f.T_world_cam_gt)

    upright = FeatureMatcher(k, FeatureConfig(), DEPTH_RANGE)
    upside_down = FeatureMatcher(flipped, FeatureConfig(), DEPTH_RANGE)
    a = upright.pose(upright.detect(f1.color, f1), upright.detect(f0.color, f0), f0.T_world_cam_gt)
    g0, g1 = flip(f0), flip(f1)
    b = upside_down.pose(upside_down.detect(g1.color, g1), upside_down.detect(g0.color, g0), f0.T_world_cam_gt)
    assert a is not None and b is not None
    for fit in (a, b):  # a mirror image gives ORB other keypoints: as close, not the same
        m, deg = pose_distance(fit.T_world_cam, f1.T_world_cam_gt)
        assert m < 0.02 and deg < 0.5, (m, deg)


def test_no_texture_no_fit():
    seq, f0, _ = two_views()
    matcher = FeatureMatcher(seq.intrinsics, FeatureConfig(), DEPTH_RANGE)
    grey = np.full_like(f0.color, 128)
    blank = matcher.detect(grey, f0)
    assert len(blank) == 0
    assert matcher.pose(blank, matcher.detect(f0.color, f0), np.eye(4)) is None


def test_keypoints_on_a_depth_edge_or_without_depth_have_no_point():
    """A random texture whose left half is 1 m away and right half 3 m away: keypoints next to the
    edge column (their 3 x 3 depth spreads over 3 % of it), in a hole, or beyond the depth range
    have no 3-D point; the others lie on their plane."""
    h, w = 240, 320
    blocks = np.random.default_rng(0).integers(0, 256, (h // 6 + 1, w // 6 + 1)).astype(np.uint8)
    color = np.repeat(np.kron(blocks, np.ones((6, 6), np.uint8))[:h, :w, None], 3, axis=2)
    u = np.arange(w)[None, :].repeat(h, axis=0)
    depth = np.where(u < 160, 1.0, 3.0).astype(np.float32)
    depth[:, 60:80] = 0.0  # a hole
    depth[:, 260:] = 6.0  # beyond the range
    k = Intrinsics(w, h, 300.0, 300.0, (w - 1) / 2, (h - 1) / 2)
    feats = FeatureMatcher(k, FeatureConfig(), DEPTH_RANGE).detect(color, Frame(0, 0.0, depth))
    px = np.rint(feats.pixels).astype(int)
    has = np.isfinite(feats.points_cam[:, 0])
    near_edge = np.abs(px[:, 0] - 159.5) <= 0.5  # their window holds both depths
    in_hole = (px[:, 0] >= 59) & (px[:, 0] <= 80)
    beyond = px[:, 0] >= 259
    assert len(feats) > 100 and has.sum() > 50 and near_edge.sum() > 2 and (in_hole | beyond).sum() > 10
    assert not np.any(has & (near_edge | in_hole | beyond))
    z = feats.points_cam[has, 2]
    np.testing.assert_allclose(z, np.where(px[has, 0] < 160, 1.0, 3.0), atol=1e-6)


def test_depth_at_reads_the_raw_image_with_its_rules():
    raw = np.array([[0, 1000, 2000, 65535]], np.uint16)
    frame = Frame(0, 0.0, depth_raw=raw, depth_scale=1000.0, depth_raw_max=65534)
    z = depth_at(frame, np.arange(4), np.zeros(4, np.intp), (0.2, 1.5))
    np.testing.assert_allclose(z, [0.0, 1.0, 0.0, 0.0])  # invalid, kept, beyond the range, above raw max
    metres = Frame(0, 0.0, np.array([[np.nan, 0.5, 0.1]], np.float32))
    np.testing.assert_allclose(depth_at(metres, np.arange(3), np.zeros(3, np.intp), (0.2, 1.5)), [0.0, 0.5, 0.0])


def test_the_live_depth_fixes_what_reprojection_leaves_loose():
    """Points 3-4 m away seen through a narrow view with 1 px of keypoint noise: reprojection alone
    leaves the distance along the view loose; with the live depth (noise as the sensor's) the
    refined pose is several times closer in that direction."""
    rng = np.random.default_rng(0)
    n, f = 200, 525.0
    points = np.stack([rng.uniform(-0.4, 0.4, n), rng.uniform(-0.3, 0.3, n), rng.uniform(3.0, 4.0, n)], axis=1)
    T = exp_se3(np.array([0.01, -0.02, 0.005, 0.04, 0.01, 0.05]))
    live = points @ T[:3, :3].T + T[:3, 3]
    pixels = live[:, :2] / live[:, 2:] + rng.normal(0.0, 1.0 / f, (n, 2))
    z = live[:, 2] + rng.normal(0.0, 0.01, n)
    start = T.copy()
    start[:3, 3] += [0.01, -0.01, 0.08]
    with_depth = refine(start, points, pixels, z, f)
    without = refine(start, points, pixels, np.full(n, np.nan), f)
    along = lambda A: abs(inverse(A)[2, 3] - inverse(T)[2, 3])  # noqa: E731
    assert along(with_depth) < 0.004
    assert along(with_depth) < 0.25 * along(without), (along(with_depth), along(without))


@pytest.mark.parametrize("bad", [dict(min_inliers=3), dict(match_ratio=0.0), dict(icp_agreement_m=0.0),
                                 dict(min_inliers=200, agreement_inliers=100)])
def test_feature_config_rejects_nonsense(bad):
    with pytest.raises(ValueError, match="FeatureConfig"):
        FeatureConfig(**bad)
