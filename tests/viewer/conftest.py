"""Shared fixtures for the viewer / AR tests: a small fused synthetic scene and an EGL context."""
from __future__ import annotations

import pytest

SIZE = (160, 120)


def small_config():
    from vkfusion.config import FusionConfig

    return FusionConfig(map="dense", volume_resolution=(128, 128, 128))


def synthetic_loader(n_frames: int):
    from vkfusion.loaders import SyntheticLoader

    return SyntheticLoader(n_frames=n_frames, width=SIZE[0], height=SIZE[1])


@pytest.fixture(scope="module")
def fused():
    """(SyntheticSequence, KinectFusion, last TrackingResult) after fusing 8 frames at 160x120."""
    from vkfusion.fusion import KinectFusion
    from vkfusion.synthetic import SyntheticSequence

    seq = SyntheticSequence(n_frames=8, width=SIZE[0], height=SIZE[1])
    fusion = KinectFusion(seq.intrinsics, small_config())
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
