"""Prediction coverage (issue: sparse map): after integrating one frame, a raycast from the same
pose returns a surface for >= 95 % of its valid depth pixels away from depth edges, at 1 cm voxels,
on real frames and on synthetic rooms with Kinect-like noise and missing pixels."""
from __future__ import annotations

import numpy as np
import pytest
from data_paths import dataset

from vkfusion import SparseTSDFVolume, TSDFVolume
from vkfusion.eval.coverage import prediction_coverage
from vkfusion.loaders import SevenScenesLoader, SyntheticLoader, TUMLoader
from vkfusion.synthetic import NoiseModel

VOXEL_M = 0.01
DEPTH_MAX_M = 5.0  # the dense volume below reaches 5.12 m ahead of the camera


def _map(kind: str):
    if kind == "sparse":
        return SparseTSDFVolume(VOXEL_M, 0.04)
    side = 512 * VOXEL_M
    return TSDFVolume(512, VOXEL_M, (-side / 2, -side / 2, 0.0), 0.04)


MAPS = pytest.mark.parametrize("kind", ["sparse", "dense"])


def _coverage(volume, frame, intrinsics) -> float:
    depth = np.where(frame.depth_m <= DEPTH_MAX_M, frame.depth_m, 0.0).astype(np.float32)
    volume.integrate(depth, intrinsics, np.eye(4))
    _, _, predicted = volume.raycast(intrinsics, np.eye(4))
    return prediction_coverage(depth, predicted)


@MAPS
@pytest.mark.parametrize("seed,missing", [(0, 0.005), (3, 0.02)])
def test_synthetic_room_with_noise_and_missing_pixels(ctx, kind, seed, missing):
    loader = SyntheticLoader(n_frames=1, seed=seed, noise=NoiseModel(missing_fraction=missing))
    coverage = _coverage(_map(kind), next(iter(loader)), loader.intrinsics)
    assert coverage >= 0.95, coverage


@MAPS
@pytest.mark.realdata
@pytest.mark.parametrize("name,cls", [("7scenes-redkitchen", SevenScenesLoader),
                                      ("tum-fr3-long-office-household-16", TUMLoader)])
def test_real_first_frame(ctx, kind, name, cls):
    with cls(dataset(name), max_frames=1) as loader:
        coverage = _coverage(_map(kind), next(iter(loader)), loader.intrinsics)
    assert coverage >= 0.95, coverage


@pytest.mark.realdata
@pytest.mark.parametrize("name,first,last", [("7scenes-redkitchen", 10, 40),
                                             ("tum-fr3-long-office-household-16", 4, 15)])
def test_tracking_prediction_mid_sequence(ctx, name, first, last):
    """The prediction tracking uses (160x120, searched near each pixel's own filtered depth) covers
    >= 95 % of the valid pixels of that level, mean over frames first..last of a default run
    (measured 97.6 % kitchen, 97.0 % TUM fr3; 93.0 / 87.6 % when every pixel searched near the
    nearest depth of its 3x3 neighbourhood, which put the background beside each nearer object
    out of reach)."""
    from vkfusion import FusionConfig, KinectFusion
    from vkfusion.loaders import open as open_data

    coverage = []
    with open_data(dataset(name), max_frames=last + 1) as loader:
        fusion = KinectFusion(loader.intrinsics, FusionConfig())
        for frame in loader:
            assert fusion.process(frame).tracked
            if frame.index >= first:
                coverage.append(fusion.prediction_coverage())
    assert len(coverage) == last - first + 1
    assert np.mean(coverage) >= 0.95, coverage
