"""Shared fixtures for the viewer / AR tests: a small fused synthetic scene and an EGL context."""
from __future__ import annotations

import pytest

SIZE = (160, 120)
MAPS = ("sparse", "dense")


def small_config(map_kind: str = "sparse"):
    """Both maps at the same voxel edge: a dense 128^3 box of 3 m, or sparse blocks of 3/128 m voxels."""
    from vkfusion.config import FusionConfig

    if map_kind == "dense":
        return FusionConfig(map="dense", volume_resolution=(128, 128, 128), volume_size_m=3.0)
    return FusionConfig(voxel_size_m=3.0 / 128)


def synthetic_loader(n_frames: int):
    from vkfusion.loaders import SyntheticLoader

    return SyntheticLoader(n_frames=n_frames, width=SIZE[0], height=SIZE[1])


@pytest.fixture(scope="module", params=MAPS)
def fused(request):
    """(SyntheticSequence, KinectFusion, last TrackingResult) after fusing 8 frames at 160x120, per map."""
    from vkfusion.fusion import KinectFusion
    from vkfusion.synthetic import SyntheticSequence

    seq = SyntheticSequence(n_frames=8, width=SIZE[0], height=SIZE[1])
    fusion = KinectFusion(seq.intrinsics, small_config(request.param))
    for frame in seq:
        result = fusion.process(frame)
    assert result.tracked
    return seq, fusion, result


@pytest.fixture(scope="module")
def gl():
    from vkfusion.viewer.gl import offscreen_context
    from vkfusion.viewer.renderer import Painter

    ctx = offscreen_context()
    yield ctx, Painter(ctx)
    ctx.release()
