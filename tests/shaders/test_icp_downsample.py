"""icp_downsample.comp (the ICP model pyramid) against vkfusion.reference.icp.icp_downsample."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import _native
from vkfusion.engine import Buffer, CommandStream
from vkfusion.reference.icp import icp_downsample

SIZES = [(1, 1), (2, 2), (1, 7), (7, 5), (33, 17), (161, 121)]


def smooth_maps(w: int, h: int, seed: int, invalid: float = 0.1):
    """A wavy surface (vertices 1.5..2.5 m, unit normals) with random invalid pixels and a few
    2 cm depth steps, so the spread rule both passes and rejects 2x2 blocks."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    z = 2.0 + 0.3 * np.sin(u / 5.0) * np.cos(v / 7.0) + (rng.random((h, w)) < 0.05) * 0.2
    vert = np.stack([(u - w / 2) * z / 300.0, (v - h / 2) * z / 300.0, z, np.ones_like(z)], axis=-1)
    nrm = np.concatenate([rng.normal(0.0, 0.3, (h, w, 2)), -np.ones((h, w, 1))], axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    nrm = np.concatenate([nrm, np.ones((h, w, 1))], axis=-1)
    nrm[rng.random((h, w)) < 0.02, :3] *= -1.0
    vert[rng.random((h, w)) < invalid] = 0.0
    nrm[rng.random((h, w)) < invalid / 2] = 0.0
    return vert.astype(np.float32), nrm.astype(np.float32)


def map_buffer(ctx, array: np.ndarray) -> Buffer:
    buf = Buffer(ctx, array.nbytes, "device", "test map")
    buf.upload(np.ascontiguousarray(array))
    return buf


def download_map(buf: Buffer, shape) -> np.ndarray:
    return np.frombuffer(buf.download(int(np.prod(shape)) * 4), np.float32).reshape(shape)


def gpu_downsample(ctx, vert, nrm, max_spread_m):
    h, w = vert.shape[:2]
    dh, dw = max(1, h // 2), max(1, w // 2)
    icp = _native.Icp(ctx, w, h, 1, True, True, 0, 0.0, 0.0, 0)
    src_v, src_n = map_buffer(ctx, vert), map_buffer(ctx, nrm)
    out_v, out_n = Buffer(ctx, dw * dh * 16), Buffer(ctx, dw * dh * 16)
    stream = CommandStream(ctx)
    stream.begin()
    icp.record_downsample(stream, src_v, src_n, w, h, out_v, out_n, max_spread_m)
    stream.submit()
    stream.wait()
    return download_map(out_v, (dh, dw, 4)), download_map(out_n, (dh, dw, 4))


@pytest.mark.parametrize("size", SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
def test_downsample_matches_reference(ctx, size):
    w, h = size
    vert, nrm = smooth_maps(w, h, seed=w + 100 * h)
    gpu_v, gpu_n = gpu_downsample(ctx, vert, nrm, 0.05)
    ref_v, ref_n = icp_downsample(vert, nrm, 0.05)
    np.testing.assert_array_equal(gpu_v[..., 3], ref_v[..., 3])  # validity decided identically
    np.testing.assert_allclose(gpu_v, ref_v, rtol=0, atol=1e-6)  # metres; float32 mean of 4
    np.testing.assert_allclose(gpu_n, ref_n, rtol=0, atol=1e-6)  # unit normals


def test_downsample_rule_keeps_and_rejects(ctx):
    vert, nrm = smooth_maps(161, 121, seed=5)
    ref_v, _ = icp_downsample(vert, nrm, 0.05)
    kept = ref_v[..., 3].mean()
    assert 0.4 < kept < 0.9  # guards the test data: both outcomes occur
    gpu_v, _ = gpu_downsample(ctx, vert, nrm, 0.05)
    assert gpu_v[..., 3].mean() == kept


def test_downsample_all_invalid(ctx):
    vert, nrm = smooth_maps(33, 17, seed=1)
    gpu_v, gpu_n = gpu_downsample(ctx, np.zeros_like(vert), nrm, 0.05)
    assert np.all(gpu_v == 0.0) and np.all(gpu_n == 0.0)


def test_downsample_rejects_small_output(ctx):
    icp = _native.Icp(ctx, 8, 8, 1, True, True, 0, 0.0, 0.0, 0)
    src, small = Buffer(ctx, 64 * 16), Buffer(ctx, 15 * 16)
    stream = CommandStream(ctx)
    stream.begin()
    with pytest.raises(ValueError, match="downsample output vertex"):
        icp.record_downsample(stream, src, src, 8, 8, small, src, 0.05)
    stream.submit()
    stream.wait()
