"""icp_transform.comp (rigid transform of a vertex + normal map pair) against vkfusion.reference.icp.icp_transform."""
from __future__ import annotations

import numpy as np
import pytest
from test_icp_downsample import download_map, map_buffer, smooth_maps

from vkfusion import _native
from vkfusion.engine import Buffer, CommandStream
from vkfusion.reference.icp import icp_transform
from vkfusion.se3 import exp_so3


def _pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = exp_so3(rng.standard_normal(3))
    T[:3, 3] = rng.standard_normal(3)
    return T


@pytest.mark.parametrize("size", [(1, 1), (7, 5), (33, 17), (65, 1)], ids=["1x1", "7x5", "33x17", "65x1"])
def test_transform_matches_reference(ctx, size):
    w, h = size
    vert, nrm = smooth_maps(w, h, seed=w * h)
    T = _pose(w + h)
    icp = _native.Icp(ctx, w, h, 1, True, True, 0, 0.0, 0.0, 0)
    src_v, src_n = map_buffer(ctx, vert), map_buffer(ctx, nrm)
    out_v, out_n = Buffer(ctx, vert.nbytes), Buffer(ctx, nrm.nbytes)
    stream = CommandStream(ctx)
    stream.begin()
    icp.record_transform(stream, src_v, src_n, T, w * h, out_v, out_n)
    stream.submit()
    stream.wait()
    ref_v, ref_n = icp_transform(vert, nrm, T)
    np.testing.assert_array_equal(download_map(out_v, vert.shape)[..., 3], ref_v[..., 3])
    np.testing.assert_allclose(download_map(out_v, vert.shape), ref_v, rtol=0, atol=2e-6)  # m, |v| <= 5
    np.testing.assert_allclose(download_map(out_n, nrm.shape), ref_n, rtol=0, atol=1e-6)  # unit normals


def test_transform_all_invalid(ctx):
    vert, nrm = smooth_maps(7, 5, seed=2)
    vert[:] = 0.0
    icp = _native.Icp(ctx, 7, 5, 1, True, True, 0, 0.0, 0.0, 0)
    out_v, out_n = Buffer(ctx, vert.nbytes), Buffer(ctx, nrm.nbytes)
    for b in (out_v, out_n):
        b.upload(np.full(35 * 4, 7.0, np.float32))
    src_v, src_n = map_buffer(ctx, vert), map_buffer(ctx, nrm)
    stream = CommandStream(ctx)
    stream.begin()
    icp.record_transform(stream, src_v, src_n, _pose(1), 35, out_v, out_n)
    stream.submit()
    stream.wait()
    assert np.all(download_map(out_v, vert.shape) == 0.0) and np.all(download_map(out_n, nrm.shape) == 0.0)
