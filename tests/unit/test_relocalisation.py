"""vkfusion.tracking.relocalisation: coarse depth, fern codes, the keyframe database's policy and lookup."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.config import FusionConfig, RelocalisationConfig
from vkfusion.reference.surface_measurement import smooth_scene_depth_m
from vkfusion.tracking.relocalisation import FernEncoder, KeyframeDatabase, coarse_depth_m, dissimilarity

from keyframe_scene import INTR, yaw_pose


def _other_view(depth_m: np.ndarray, k: int) -> np.ndarray:
    """The test scene seen from elsewhere: shifted sideways by k x 50 px and k x 30 % farther."""
    return (np.roll(depth_m, 50 * k, axis=1) * (1.0 + 0.3 * k)).astype(np.float32)


def test_coarse_depth_means_valid_pixels_and_drops_mostly_invalid_cells():
    depth = np.zeros((5, 7), np.float32)  # cells of 2 x 2: 2 x 3 cells, the last row and column ignored
    depth[0:2, 0:2] = [[1.0, 2.0], [3.0, 0.0]]  # 3 of 4 valid: mean 2
    depth[0:2, 2:4] = [[1.0, 0.0], [0.0, 5.0]]  # 2 of 4: exactly half, kept: mean 3
    depth[0:2, 4:6] = [[1.0, 0.0], [0.0, 0.0]]  # 1 of 4: invalid
    depth[2:4, 0:2] = np.nan  # non-finite counts as invalid
    depth[4, :] = 9.0
    depth[:, 6] = 9.0
    out = coarse_depth_m(depth, 2)
    assert out.shape == (2, 3) and out.dtype == np.float32
    np.testing.assert_allclose(out, [[2.0, 3.0, 0.0], [0.0, 0.0, 0.0]])


@pytest.mark.parametrize("shape,cell", [((1, 1), 1), ((3, 5), 1), ((31, 17), 4)])
def test_coarse_depth_awkward_sizes_and_all_invalid(shape, cell):
    depth = np.zeros(shape, np.float32)
    assert not np.any(coarse_depth_m(depth, cell))
    depth[:] = 1.5
    np.testing.assert_array_equal(coarse_depth_m(depth, cell), np.full((shape[0] // cell, shape[1] // cell), 1.5))


def test_coarse_depth_rejects_bad_input():
    with pytest.raises(ValueError, match="2-D"):
        coarse_depth_m(np.zeros(4, np.float32), 2)


def test_fern_codes_are_seeded_and_tell_views_apart():
    config = RelocalisationConfig()
    a = FernEncoder(INTR, config, 0.2, 4.0)
    b = FernEncoder(INTR, config, 0.2, 4.0)
    view1 = smooth_scene_depth_m(120, 160, seed=1)
    view2 = _other_view(view1, 1)
    code1, valid1 = a.code(view1)
    assert code1.shape == (config.ferns,) and code1.max() < 2 ** config.fern_bits and valid1 > 0.9
    np.testing.assert_array_equal(code1, b.code(view1)[0])
    noisy = view1 + np.random.default_rng(0).normal(0.0, 0.003, view1.shape).astype(np.float32) * (view1 > 0)
    same = dissimilarity(code1[None], a.code(noisy)[0])[0]
    other = dissimilarity(code1[None], a.code(view2)[0])[0]
    assert same < 0.1 and other > 0.3, (same, other)
    code0, valid0 = a.code(np.zeros((120, 160), np.float32))
    assert valid0 == 0.0 and not np.any(code0)  # an invalid cell answers "not deeper" to every test


def test_keyframes_are_added_only_at_novel_poses():
    config = RelocalisationConfig(keyframe_translation_m=0.15, keyframe_rotation_deg=10.0)
    db = KeyframeDatabase(INTR, config, 0.2, 4.0)
    depth = smooth_scene_depth_m(120, 160, seed=3)
    assert db.offer(depth, yaw_pose())
    assert not db.offer(depth, yaw_pose((0.1, 0.0, 0.0), 5.0))  # near in both
    assert db.offer(depth, yaw_pose((0.1, 0.0, 0.0), 12.0))  # near, but turned beyond 10 degrees
    assert db.offer(depth, yaw_pose((0.2, 0.0, 0.0)))  # 20 cm from the first; 10 cm but 12 degrees from the second
    assert len(db) == 3 and db.poses.shape == (3, 4, 4)
    assert not db.offer(np.zeros((120, 160), np.float32), yaw_pose((5.0, 0.0, 0.0)))  # no valid depth
    db.reset()
    assert len(db) == 0 and db.candidates(depth) == []


def test_max_keyframes_caps_the_database():
    db = KeyframeDatabase(INTR, RelocalisationConfig(max_keyframes=2), 0.2, 4.0)
    depth = smooth_scene_depth_m(120, 160, seed=3)
    assert [db.offer(depth, yaw_pose((float(i), 0.0, 0.0))) for i in range(4)] == [True, True, False, False]


def test_candidates_rank_the_matching_view_first():
    config = RelocalisationConfig(candidates=2)
    db = KeyframeDatabase(INTR, config, 0.2, 4.0)
    base = smooth_scene_depth_m(120, 160, seed=10)
    views = [_other_view(base, k) for k in range(3)]
    poses = [yaw_pose((float(s), 0.0, 0.0), 30.0 * s) for s in range(3)]
    for view, pose in zip(views, poses):
        assert db.offer(view, pose)
    found = db.candidates(views[1] * 1.001)
    assert len(found) <= 2 and found[0][1] < 0.1
    np.testing.assert_array_equal(found[0][0], poses[1])
    assert db.candidates(np.zeros((120, 160), np.float32)) == []  # nothing to look up with
    strict = KeyframeDatabase(INTR, RelocalisationConfig(max_dissimilarity=0.0), 0.2, 4.0)
    strict.offer(views[0], poses[0])
    assert strict.candidates(views[2]) == []  # beyond max_dissimilarity


BAD_CONFIGS = [({"keyframe_translation_m": 0.0}, "spacing"), ({"candidates": 0}, "candidates"),
               ({"fern_bits": 17}, "fern_bits"), ({"max_dissimilarity": 1.5}, "max_dissimilarity")]


@pytest.mark.parametrize("changes,match", BAD_CONFIGS)
def test_bad_relocalisation_config_is_rejected(changes, match):
    with pytest.raises(ValueError, match=match):
        RelocalisationConfig(**changes)


def test_fusion_config_carries_the_relocalisation_defaults():
    assert FusionConfig().relocalisation == RelocalisationConfig()
    assert FusionConfig().to_dict()["relocalisation"]["enabled"] is True
