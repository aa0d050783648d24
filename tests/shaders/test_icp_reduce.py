"""icp_reduce(+_shared) + icp_reduce_final against vkfusion.reference.icp.icp_reduce."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import _native
from vkfusion.config import FusionConfig
from vkfusion.engine import Buffer, CommandStream
from vkfusion.reference.icp import SIGMA_LATERAL_RAD, associate, icp_reduce, noise_weight
from vkfusion.reference.icp_intensity import icp_intensity_gradient
from vkfusion.se3 import exp_so3

SIZES = [(1, 1), (7, 5), (33, 17), (160, 120), (640, 480)]
SPREAD_M = FusionConfig().icp_downsample_max_spread_m


def _pose(rng, angle_rad: float, shift_m: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = exp_so3(rng.standard_normal(3) * angle_rad)
    T[:3, 3] = rng.standard_normal(3) * shift_m
    return T


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _gpu_map(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    out = np.zeros((*points.shape[:2], 4), np.float32)
    out[valid, :3] = points[valid]
    out[valid, 3] = 1.0
    return out


def random_pair(w: int, h: int, seed: int):
    """Random model maps (world, random depth and roughly camera-facing normals) seen from T_model,
    and live maps (camera frame of a nearby T_est) of the same points moved along their model ray
    by -7..12 cm (some beyond the 0.1 m distance threshold; the mean shift keeps J^T r from
    cancelling to ~0, where float32 per-pixel rounding would dominate it), with tilted normals (some beyond
    20 degrees). 4 % of the live points move 1..3 pixels to a neighbour's ray (mostly rejected by
    distance; a few leave the image). Every projection stays >= 0.2 px from a rounding boundary,
    so float32 and float64 associate the same pixels."""
    rng = np.random.default_rng(seed)
    intr = np.array([0.8 * w + 1.0, 0.8 * w + 1.0, (w - 1) / 2, (h - 1) / 2], np.float32)
    T_model = _pose(rng, 0.5, 0.5)
    T_model[:3, 3] += (0.5, -0.3, 1.0)
    # T_est as the GPU receives it (float32), so both sides linearise at the same pose: J^T r is a
    # cancelling sum (|sum J r| ~ 1e-3 sum |J r|) and a 1e-7 pose change would move it by ~1e-4.
    T_est = (T_model @ _pose(rng, 0.02, 0.02)).astype(np.float32).astype(np.float64)
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    z = rng.uniform(0.8, 3.0, (h, w))

    def ray_points(du, dv, depth):
        x = (u + du - intr[2]) * depth / intr[0]
        y = (v + dv - intr[3]) * depth / intr[1]
        return np.stack([x, y, depth], axis=-1) @ T_model[:3, :3].T + T_model[:3, 3]

    p_world = ray_points(0.0, 0.0, z)
    n_world = _unit(T_model[:3, 3] - p_world + rng.standard_normal((h, w, 3)) * 0.5 * z[..., None])
    hop = (rng.random((h, w)) < 0.04) * rng.integers(1, 4, (2, h, w)) * rng.choice([-1, 1], (2, h, w))
    jitter = rng.uniform(-0.3, 0.3, (2, h, w))
    live_world = ray_points(hop[0] + jitter[0], hop[1] + jitter[1], z + rng.uniform(-0.07, 0.12, (h, w)))
    live_cam = (live_world - T_est[:3, 3]) @ T_est[:3, :3]
    live_n_cam = _unit(n_world + rng.standard_normal((h, w, 3)) * 0.25) @ T_est[:3, :3]
    maps = [
        _gpu_map(live_cam.astype(np.float32), rng.random((h, w)) > 0.1),
        _gpu_map(live_n_cam.astype(np.float32), rng.random((h, w)) > 0.05),
        _gpu_map(p_world.astype(np.float32), rng.random((h, w)) > 0.1),
        _gpu_map(n_world.astype(np.float32), rng.random((h, w)) > 0.05),
    ]
    _drop_borderline(maps, T_est, T_model, intr)
    return maps, T_est, T_model, intr


def _drop_borderline(maps, T_est, T_model, intr, margin=1e-5, model_shift=0):
    """Invalidate live pixels whose squared distance (m^2) or normal cosine lies within `margin`
    of its threshold, where float32 rounding may decide differently from float64."""
    _, ok, v_w, n_w, vm, nm = associate(*maps, T_est, T_model, intr, 1e9, 180.0, model_shift)
    d2 = np.sum((v_w - vm) ** 2, axis=1)
    cos = np.sum(n_w * nm, axis=1)
    near = ok & ((np.abs(d2 - 0.1**2) < margin) | (np.abs(cos - np.cos(np.deg2rad(20.0))) < margin))
    maps[0][near.reshape(maps[0].shape[:2])] = 0.0


def run_reduce(ctx, maps, T_est, T_model, intr, use_subgroups=True, noise_weights=True, model_shift=0,
               intensity=None, weight_m=0.0, max_difference=0.0, T_reference=None, huber=1.0):
    """One level-0 reduction on the GPU (model maps `model_shift` levels coarser; intensity: (live
    (H, W), reference (H, W, 4)) for the photometric term, the reference seen from T_reference,
    default T_model, residuals Huber-weighted at `huber`); returns the 32 result floats (as
    float64) and the stream."""
    h, w = maps[0].shape[:2]
    icp = _native.Icp(ctx, w, h, model_shift + 1, use_subgroups, noise_weights, model_shift, weight_m,
                      max_difference, 1)
    if intensity is not None:
        icp.live_intensity(0).upload(np.ascontiguousarray(intensity[0], np.float32))
        icp.reference_intensity(0).upload(np.ascontiguousarray(intensity[1], np.float32))
    assert icp.uses_subgroups == (use_subgroups and ctx.selected["subgroup_arithmetic"])
    bufs = []
    for m in maps:
        b = Buffer(ctx, m.nbytes, "device", "test map")
        b.upload(np.ascontiguousarray(m))
        bufs.append(b)
    stream = CommandStream(ctx)
    stream.begin()
    icp.record_model_pyramid(stream, bufs[2], bufs[3], SPREAD_M)
    icp.record_reduce(stream, 0, bufs[0], bufs[1], T_est, T_model, T_model if T_reference is None else T_reference,
                      intr, 0.1, 20.0, intensity is not None, huber)
    stream.submit()
    stream.wait()
    return icp.read_result().astype(np.float64), stream


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-30))


@pytest.mark.parametrize("size", SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
@pytest.mark.parametrize("use_subgroups", [True, False], ids=["subgroup", "shared"])
@pytest.mark.parametrize("noise_weights", [True, False], ids=["weighted", "unweighted"])
def test_reduce_matches_reference(ctx, size, use_subgroups, noise_weights):
    w, h = size
    maps, T_est, T_model, intr = random_pair(w, h, seed=w * 1000 + h)
    gpu, stream = run_reduce(ctx, maps, T_est, T_model, intr, use_subgroups, noise_weights)
    ref = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, noise_weights=noise_weights)
    assert gpu[29] == ref[29]  # valid live pixels: exact integer count
    assert gpu[28] == ref[28]  # inliers: exact (borderline pixels are dropped from the inputs)
    if ref[28] == 0:
        assert np.all(gpu[:28] == 0.0)
        return
    assert _rel(gpu[:21], ref[:21]) <= 1e-4  # J^T J, Frobenius over the 21 unique entries
    assert _rel(gpu[21:27], ref[21:27]) <= 1e-4  # J^T r
    assert _rel(gpu[27:28], ref[27:28]) <= 1e-4  # sum r^2
    assert stream.stage_ms["icp"] > 0.0


def random_intensity(maps, T_est, T_model, intr, max_difference, seed):
    """A smooth random texture as the reference (seen from T_model) and the live intensity of the
    same surface points sampled from it, plus noise and 10 % of pixels off by 0.3..0.6 (beyond
    max_difference, left out). Live pixels whose projection lies within 1e-3 px of the bilinear
    support's edge, or whose residual lies within 1e-4 of max_difference, are invalidated (float32
    and float64 would decide them differently)."""
    rng = np.random.default_rng(seed)
    h, w = maps[0].shape[:2]
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    f = rng.uniform(0.05, 0.4, 4)
    grey = 0.5 + 0.2 * np.sin(f[0] * u + f[1] * v) + 0.15 * np.cos(f[2] * u - f[3] * v)
    reference = icp_intensity_gradient(grey.astype(np.float32))
    vc = maps[0].reshape(-1, 4).astype(np.float64)
    v_w = vc[:, :3] @ T_est[:3, :3].T + T_est[:3, 3]
    p = (v_w - T_model[:3, 3]) @ T_model[:3, :3]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.stack([intr[0] * p[:, 0] / p[:, 2] + intr[2], intr[1] * p[:, 1] / p[:, 2] + intr[3]], axis=1)
    qc = np.clip(np.nan_to_num(q), 0, [w - 1, h - 1])
    sample = grey[np.round(qc[:, 1]).astype(int), np.round(qc[:, 0]).astype(int)]
    live = sample + rng.normal(0.0, 0.01, len(sample)) + (rng.random(len(sample)) < 0.1) * rng.uniform(0.3, 0.6)
    near_edge = np.any((np.abs(q) < 1e-3) | (np.abs(q - [w - 1, h - 1]) < 1e-3), axis=1)
    from vkfusion.reference.icp import photometric_terms
    use, r, _ = photometric_terms(v_w, np.ones(len(v_w), bool), live.reshape(h, w), reference, T_model, intr, 10.0)
    near_cut = np.zeros(len(v_w), bool)
    near_cut[use] = np.abs(np.abs(r) - max_difference) < 1e-4
    maps[0].reshape(-1, 4)[near_edge | near_cut] = 0.0
    return live.reshape(h, w).astype(np.float32), reference


PHOTOMETRIC_SIZES = [(1, 1), (2, 2), (7, 5), (33, 17), (160, 120)]


@pytest.mark.parametrize("size", PHOTOMETRIC_SIZES, ids=[f"{w}x{h}" for w, h in PHOTOMETRIC_SIZES])
@pytest.mark.parametrize("use_subgroups", [True, False], ids=["subgroup", "shared"])
@pytest.mark.parametrize("huber", [1.0, 0.01], ids=["no-kernel", "huber"])
def test_reduce_with_photometric_term_matches_reference(ctx, size, use_subgroups, huber):
    """The photometric term (weight 0.05 m, differences above 0.2 left out, Huber's kernel at
    `huber`: 1 leaves every residual its full weight) beside the point-to-plane one; tolerances as
    test_reduce_matches_reference, the photometric pixel count exact."""
    w, h = size
    maps, T_est, T_model, intr = random_pair(w, h, seed=w * 1000 + h + 5)
    intensity = random_intensity(maps, T_est, T_model, intr, 0.2, seed=w + h)
    gpu, _ = run_reduce(ctx, maps, T_est, T_model, intr, use_subgroups, intensity=intensity, weight_m=0.05,
                        max_difference=0.2, huber=huber)
    ref = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, live_intensity=intensity[0], reference=intensity[1],
                     photometric_weight_m=0.05, max_intensity_difference=0.2, intensity_huber=huber)
    plain = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0)
    if huber < 1.0 and w * h >= 160 * 120:  # the kernel weighs the term down
        full = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, live_intensity=intensity[0],
                          reference=intensity[1], photometric_weight_m=0.05, max_intensity_difference=0.2)
        assert _rel(ref[:21] - plain[:21], full[:21] - plain[:21]) > 0.1
    assert gpu[29] == ref[29] and gpu[28] == ref[28] and gpu[31] == ref[31]
    if w * h >= 160 * 120:  # the term is there, leaves some pixels out, and changes the system
        assert 0.5 * ref[28] < ref[31] < 0.95 * ref[28]
        assert _rel(ref[:21], plain[:21]) > 0.01
    if ref[28] == 0:
        assert np.all(gpu[:29] == 0.0) and np.all(gpu[30:] == 0.0)
        return
    assert _rel(gpu[:21], ref[:21]) <= 1e-4
    assert _rel(gpu[21:27], ref[21:27]) <= 1e-4
    assert _rel(gpu[27:28], ref[27:28]) <= 1e-4
    if ref[31] > 0:
        assert _rel(gpu[30:31], ref[30:31]) <= 1e-4
        assert np.all(plain[30:] == 0.0)


def _moved(T: np.ndarray, seed: int) -> np.ndarray:
    """T moved by a few centimetres and degrees: a reference seen from a frame a few steps back."""
    from vkfusion.se3 import exp_so3

    rng = np.random.default_rng(seed)
    step = np.eye(4)
    step[:3, :3], step[:3, 3] = exp_so3(rng.uniform(-0.035, 0.035, 3)), rng.uniform(-0.03, 0.03, 3)
    return T @ step


@pytest.mark.parametrize("size", PHOTOMETRIC_SIZES, ids=[f"{w}x{h}" for w, h in PHOTOMETRIC_SIZES])
def test_reduce_with_a_reference_seen_from_elsewhere_matches_reference(ctx, size):
    """The reference intensity seen from T_reference, not the model's pose: the GPU projects into that
    camera as the numpy reference does (tolerances as above); with T_model in its place the sums differ."""
    w, h = size
    maps, T_est, T_model, intr = random_pair(w, h, seed=w * 1000 + h + 9)
    T_ref = _moved(T_model, seed=w + h)
    intensity = random_intensity(maps, T_est, T_ref, intr, 0.2, seed=w * h)
    gpu, _ = run_reduce(ctx, maps, T_est, T_model, intr, intensity=intensity, weight_m=0.05, max_difference=0.2,
                        T_reference=T_ref)
    ref = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, live_intensity=intensity[0], reference=intensity[1],
                     photometric_weight_m=0.05, max_intensity_difference=0.2, T_world_cam_reference=T_ref)
    assert gpu[29] == ref[29] and gpu[28] == ref[28] and gpu[31] == ref[31]
    if ref[31] == 0:
        assert gpu[30] == 0.0
        return
    assert _rel(gpu[:21], ref[:21]) <= 1e-4 and _rel(gpu[21:27], ref[21:27]) <= 1e-4
    assert _rel(gpu[30:31], ref[30:31]) <= 1e-4
    if w * h >= 160 * 120:
        at_model = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, live_intensity=intensity[0],
                              reference=intensity[1], photometric_weight_m=0.05, max_intensity_difference=0.2)
        assert _rel(at_model[21:27], ref[21:27]) > 0.01


@pytest.mark.parametrize("elsewhere", [False, True], ids=["at-model", "reference-elsewhere"])
def test_photometric_jacobian_is_the_derivative_of_the_residual(elsewhere):
    """J_I of the reference against central differences of r_I over the increment
    T = Tr(c) exp(x) Tr(-c) T_est (c the model camera's centre; the reference seen from there or
    from elsewhere), on an intensity ramp, where the bilinear image and its central differences are
    exact (to 1e-4 relative of the largest: the projection is smooth at the 1e-5 step)."""
    from vkfusion.icp import apply_increment
    from vkfusion.reference.icp import photometric_terms

    maps, T_est, T_model, intr = random_pair(33, 17, seed=11)
    u, v = np.meshgrid(np.arange(33), np.arange(17))
    reference = icp_intensity_gradient((0.3 + 0.004 * u + 0.007 * v).astype(np.float32))
    live = np.full((17, 33), 0.4, np.float32)
    vc = maps[0].reshape(-1, 4).astype(np.float64)[:, :3]
    c = T_model[:3, 3]
    T_ref = _moved(T_model, seed=3) if elsewhere else T_model

    def residuals(T):
        v_w = vc @ T[:3, :3].T + T[:3, 3]
        return photometric_terms(v_w, np.ones(len(v_w), bool), live, reference, T_ref, intr, 1.0, centre=c)

    use, _, J = residuals(T_est)
    for k in range(6):
        x = np.zeros(6)
        x[k] = 1e-5
        up, r_up, _ = residuals(apply_increment(T_est, x, c))
        down, r_down, _ = residuals(apply_increment(T_est, -x, c))
        both = up & down & use
        numeric = (r_up[both[up]] - r_down[both[down]]) / 2e-5
        assert both.sum() > 100
        np.testing.assert_allclose(J[both[use], k], numeric, rtol=0, atol=1e-4 * np.abs(numeric).max())


COARSE_SIZES = [(1, 1), (7, 5), (33, 17), (160, 120)]


def coarse_model(maps, T_est, T_model, intr, shift):
    """The model maps subsampled to pyramid level `shift` (pixel 2^s i of the fine maps)."""
    h, w = maps[0].shape[:2]
    mh, mw = max(1, h >> shift), max(1, w >> shift)
    s = 1 << shift
    out = [m.copy() for m in maps[:2]] + [np.ascontiguousarray(m[::s, ::s][:mh, :mw]) for m in maps[2:]]
    _drop_borderline(out, T_est, T_model, intr, model_shift=shift)
    return out


@pytest.mark.parametrize("size", COARSE_SIZES, ids=[f"{w}x{h}" for w, h in COARSE_SIZES])
@pytest.mark.parametrize("shift", [1, 2])
@pytest.mark.parametrize("use_subgroups", [True, False], ids=["subgroup", "shared"])
def test_reduce_against_coarser_model(ctx, size, shift, use_subgroups):
    """Live level 0 associated with model maps `shift` levels coarser (ICP_MODEL_SHIFT)."""
    w, h = size
    maps, T_est, T_model, intr = random_pair(w, h, seed=w * 1000 + h + shift)
    maps = coarse_model(maps, T_est, T_model, intr, shift)
    gpu, _ = run_reduce(ctx, maps, T_est, T_model, intr, use_subgroups, model_shift=shift)
    ref = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, model_shift=shift)
    assert gpu[29] == ref[29] and gpu[28] == ref[28]
    if w * h >= 160 * 120:
        assert ref[28] > 0.4 / 4**shift * ref[29]  # a real share associates (the aligned pixels at least)
    if ref[28] == 0:
        assert np.all(gpu[:28] == 0.0)
        return
    assert _rel(gpu[:21], ref[:21]) <= 1e-4
    assert _rel(gpu[21:27], ref[21:27]) <= 1e-4
    assert _rel(gpu[27:28], ref[27:28]) <= 1e-4


def test_reference_rejects_mismatched_model_size():
    maps, T_est, T_model, intr = random_pair(33, 17, seed=1)
    with pytest.raises(ValueError, match="model maps must be 8x16"):
        icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, model_shift=1)


def test_noise_weights_change_the_normal_equations():
    maps, T_est, T_model, intr = random_pair(160, 120, seed=3)
    weighted = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, noise_weights=True)
    plain = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0, noise_weights=False)
    assert _rel(weighted[:21], plain[:21]) > 0.05 and weighted[27] == plain[27]


def _sigma_z(z):
    return 0.0012 + 0.0019 * (z - 0.4) ** 2


def test_noise_weight_follows_the_residual_variance():
    """Reference weights (float64, to 1e-9 relative): facing the camera 1 m ahead 1; facing it 3 m
    ahead (sigma_z(1) / sigma_z(3))^2; a normal across the optical axis takes only the lateral noise;
    60 degrees from facing lies between; the residual of a far point on a tilted plane off the axis
    has its axial share through n . p / z."""
    p = np.array([[0, 0, 1.0], [0, 0, 3.0], [0, 0, 2.0], [0, 0, 2.0], [0.5, -0.25, 2.0]])
    tilt = np.deg2rad(60.0)
    n = np.array([[0, 0, -1.0], [0, 0, -1.0], [1.0, 0, 0], [np.sin(tilt), 0, -np.cos(tilt)],
                  _unit(np.array([0.3, 0.2, -1.0]))])
    w = noise_weight(p, n)
    s1, s2, sl2 = _sigma_z(1.0), _sigma_z(2.0), SIGMA_LATERAL_RAD * 2.0
    along = n[4] @ p[4] / 2.0
    expected = [1.0, (s1 / _sigma_z(3.0)) ** 2, (s1 / sl2) ** 2,
                s1**2 / ((s2 * np.cos(tilt)) ** 2 + (sl2 * np.sin(tilt)) ** 2),
                s1**2 / ((s2 * along) ** 2 + sl2**2 * (n[4, :2] @ n[4, :2]))]
    np.testing.assert_allclose(w, expected, rtol=1e-9)
    assert w[1] < w[0] and w[3] > (s1 / s2) ** 2 and w[2] > w[3]


def test_reduce_associates_real_fraction(ctx):
    """Guards the random inputs: a good share of pixels must associate, and some must be rejected."""
    maps, T_est, T_model, intr = random_pair(160, 120, seed=3)
    ref = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0)
    assert 0.2 * ref[29] < ref[28] < 0.9 * ref[29]


@pytest.mark.parametrize("size", [(1, 1), (33, 17)], ids=["1x1", "33x17"])
@pytest.mark.parametrize("use_subgroups", [True, False], ids=["subgroup", "shared"])
def test_all_invalid_gives_zero(ctx, size, use_subgroups):
    w, h = size
    maps, T_est, T_model, intr = random_pair(w, h, seed=7)
    maps = [np.zeros_like(m) for m in maps]
    gpu, _ = run_reduce(ctx, maps, T_est, T_model, intr, use_subgroups)
    assert np.all(gpu == 0.0)


def test_invalid_model_only_counts_live(ctx):
    maps, T_est, T_model, intr = random_pair(33, 17, seed=8)
    maps[2] = np.zeros_like(maps[2])
    gpu, _ = run_reduce(ctx, maps, T_est, T_model, intr)
    ref = icp_reduce(*maps, T_est, T_model, intr, 0.1, 20.0)
    assert gpu[29] == ref[29] > 0
    assert np.all(gpu[:29] == 0.0)


def test_reduce_rejects_small_buffers(ctx):
    icp = _native.Icp(ctx, 8, 8, 1, True, True, 0, 0.0, 0.0, 0)
    small = Buffer(ctx, 16 * 63)
    good = Buffer(ctx, 16 * 64)
    stream = CommandStream(ctx)
    stream.begin()
    with pytest.raises(RuntimeError, match="before record_model_pyramid"):
        icp.record_reduce(stream, 0, good, good, np.eye(4), np.eye(4), np.eye(4), [1, 1, 0, 0], 0.1, 20.0, False, 1.0)
    with pytest.raises(ValueError, match="needs 1024"):
        icp.record_model_pyramid(stream, small, good, SPREAD_M)
    icp.record_model_pyramid(stream, good, good, SPREAD_M)
    with pytest.raises(ValueError, match="live vertex"):
        icp.record_reduce(stream, 0, small, good, np.eye(4), np.eye(4), np.eye(4), [1, 1, 0, 0], 0.1, 20.0, False, 1.0)
    with pytest.raises(ValueError, match="out of range"):
        icp.record_reduce(stream, 1, good, good, np.eye(4), np.eye(4), np.eye(4), [1, 1, 0, 0], 0.1, 20.0, False, 1.0)
    stream.submit()
    stream.wait()
