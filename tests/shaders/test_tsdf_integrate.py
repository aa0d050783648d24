"""TSDF integration (shaders/tsdf_integrate.comp, tsdf_brick_mark.comp, tsdf_brick_compact.comp)
against the numpy reference."""
import numpy as np
import pytest

from vkfusion import Intrinsics, TSDFVolume
from vkfusion.reference import tsdf as ref
from vkfusion.reference.raycast import look_at_pinhole

TSDF_TOL = 2 / 32767 + 1e-6  # snorm16 quantisation of the stored result + float32 arithmetic
MAX_WEIGHT = 16.0
WEIGHT_TOL = MAX_WEIGHT / 65535 + 1e-6  # one unorm16 step


def _scene(resolution, image, seed):
    """Volume of 2 cm voxels, a camera ~1.2 m from its centre looking at it, random depth around it."""
    rng = np.random.default_rng(seed)
    res = np.array(resolution)
    voxel = 0.02
    origin = -0.5 * res * voxel
    centre = origin + 0.5 * res * voxel
    eye = centre + rng.normal(size=3) * 0.2 + np.array([0.1, -0.2, -1.2])
    w, h = image
    focal = max(w, h) * 1.1 if max(w, h) > 1 else 0.1
    intr, T = look_at_pinhole(eye, centre, (0, 1, 0), 50.0, w, h)
    intr = Intrinsics(w, h, focal, focal * 0.9, intr.cx + 0.3, intr.cy - 0.2)
    extent = float(np.linalg.norm(res * voxel)) / 2
    dist = float(np.linalg.norm(eye - centre))
    depth = rng.uniform(dist - extent, dist + extent, (h, w)).astype(np.float32)
    if w * h > 1:
        depth[rng.random((h, w)) < 0.1] = 0.0  # some invalid pixels
    return dict(origin=tuple(origin), voxel=voxel, intr=intr, T=T, depth=depth, rng=rng)


def _compare(vol, s, before_t, before_w, weighting="constant"):
    r = ref.integrate(before_t, before_w, s["depth"], s["intr"], s["T"], s["origin"], s["voxel"],
                      vol.truncation_m, MAX_WEIGHT, weighting)
    ok = ~r.ambiguous
    assert r.ambiguous.mean() < 0.01
    t, w = vol.tsdf(), vol.weight()
    np.testing.assert_allclose(t[ok], r.tsdf[ok], atol=TSDF_TOL, rtol=0)
    np.testing.assert_allclose(w[ok], r.weight[ok], atol=WEIGHT_TOL, rtol=0)
    listed = vol.native.download_integrated_bricks()
    needed = ref.brick_linear_index(ref.bricks_of(r.updated & ~r.ambiguous))
    assert np.isin(needed, listed).all()  # the brick marking is conservative
    marked = ref.mark_bricks(s["depth"], s["intr"], s["T"], s["origin"], s["voxel"], vol.truncation_m, w.shape)
    marked = ref.listed_bricks(marked, np.argwhere(ref.brick_occupancy(before_w)), s["depth"], s["intr"], s["T"],
                               s["origin"], s["voxel"])
    linear = lambda b: np.sort(b[:, 0] + B[0] * (b[:, 1] + B[1] * b[:, 2]))  # noqa: E731
    B = ref.brick_resolution(w.shape)
    assert np.isin(linear(marked.sure), listed).all() and np.isin(listed, linear(marked.maybe)).all()
    assert len(np.unique(listed)) == len(listed)  # each brick listed once
    flags = vol.grid.download_brick_flags().reshape(ref.brick_resolution(w.shape)[::-1]).transpose(2, 1, 0)
    np.testing.assert_array_equal(flags != 0, ref.brick_occupancy(w))  # occupancy is exact
    return t, w, r


@pytest.mark.parametrize("resolution,image", [((1, 1, 1), (1, 1)), ((3, 5, 7), (5, 3)),
                                              ((33, 17, 9), (17, 13)), ((64, 64, 64), (160, 120))])
def test_integrate_matches_reference(ctx, resolution, image):
    s = _scene(resolution, image, seed=sum(resolution))
    vol = TSDFVolume(resolution, s["voxel"], s["origin"], truncation_m=0.06, max_weight=MAX_WEIGHT)
    t, w = vol.tsdf(), vol.weight()
    for frame in range(3):
        vol.integrate(s["depth"], s["intr"], s["T"])
        t, w, r = _compare(vol, s, t, w)
        s["depth"] = (s["depth"] * s["rng"].uniform(0.97, 1.03, s["depth"].shape)).astype(np.float32)
    assert (w > 0).any()  # something was integrated
    if resolution == (64, 64, 64):
        # random depth: the narrow bands of the pixels cover a few % of the volume, both sides
        assert (w > 0).mean() > 0.02 and (t[w > 0] < 0).any() and (t[w > 0] > 0).any()


def test_all_invalid_depth_changes_nothing(ctx):
    s = _scene((33, 17, 9), (17, 13), seed=3)
    vol = TSDFVolume((33, 17, 9), s["voxel"], s["origin"], 0.06, MAX_WEIGHT)
    vol.integrate(s["depth"], s["intr"], s["T"])
    before = vol.grid.download_tsdf()
    vol.integrate(np.zeros_like(s["depth"]), s["intr"], s["T"])
    np.testing.assert_array_equal(vol.grid.download_tsdf(), before)


def test_a_surface_behind_the_volume_marks_nothing(ctx):
    intr = Intrinsics(40, 30, 30.0, 30.0, 19.5, 14.5)
    vol = TSDFVolume(16, 0.05, (-0.4, -0.4, 0.5), 0.1, MAX_WEIGHT)
    vol.integrate(np.full((30, 40), 5.0, np.float32), intr, np.eye(4))  # surface far behind the volume
    assert np.all(vol.weight() == 0) and np.all(vol.tsdf() == 1.0)
    assert len(vol.native.download_integrated_bricks()) == 0  # no brick can reach the band
    assert not vol.grid.download_brick_flags().any()


def test_band_edges_and_brick_list(ctx):
    intr = Intrinsics(40, 30, 30.0, 30.0, 19.5, 14.5)
    vol = TSDFVolume((21, 19, 27), 0.05, (-0.4, -0.4, 0.5), 0.1, MAX_WEIGHT)
    vol.integrate(np.full((30, 40), 1.0, np.float32), intr, np.eye(4))  # plane z = 1 m, band 0.9 .. 1.1 m
    t, w = vol.tsdf(), vol.weight()
    z = (np.arange(27) + 0.5) * 0.05 + 0.5
    observed = w > 0
    assert z[observed.any(axis=(0, 1))].max() < 1.1 + 1e-6  # nothing behind the band
    in_front = observed & (z < 0.9 - 1e-6)
    assert in_front.any() and np.all(t[in_front] == 1.0)  # free space in front of the band is carved ...
    listed = vol.native.download_integrated_bricks()
    listed_mask = np.isin(np.arange(np.prod(ref.brick_resolution(w.shape))), listed)
    listed_mask = listed_mask.reshape(ref.brick_resolution(w.shape)[::-1]).transpose(2, 1, 0)
    bricks = np.argwhere(listed_mask)
    assert np.all(ref.brick_mask(bricks, w.shape)[observed])  # ... only inside the listed bricks
    assert (observed & (np.abs(z - 1.0) <= 0.1)).sum() > 500 and np.all(np.abs(t[observed]) <= 1.0)
    assert 0 < len(listed) < np.prod(ref.brick_resolution((21, 19, 27)))  # far bricks are not visited


def test_color_averaging(ctx):
    s = _scene((33, 17, 9), (17, 13), seed=5)
    vol = TSDFVolume((33, 17, 9), s["voxel"], s["origin"], 0.06, MAX_WEIGHT, color=True)
    colors = [s["rng"].integers(0, 256, (13, 17, 3)).astype(np.uint8) for _ in range(3)]
    for img in colors:
        before_t, before_w = vol.tsdf(), vol.weight()
        before_c, before_cw = vol.color().astype(np.float32), vol.color_weight()
        vol.integrate(s["depth"], s["intr"], s["T"], color=img)
        r = ref.integrate(before_t, before_w, s["depth"], s["intr"], s["T"], s["origin"], s["voxel"], 0.06,
                          MAX_WEIGHT, color=before_c, color_weight=before_cw, color_image=img)
        ok = ~r.ambiguous
        assert r.ambiguous.mean() < 0.01
        np.testing.assert_allclose(vol.color()[ok], r.color[ok], atol=0.5 + 1e-3)  # 8-bit rounding
        np.testing.assert_allclose(vol.color_weight()[ok], r.color_weight[ok], atol=1 / 16 + 1e-6)  # 1/8 units
    in_band = (vol.color_weight() > 2.9) & ok
    assert in_band.sum() > 50  # voxels coloured by all three frames average them
    mean = np.mean([c.astype(np.float64) for c in colors], axis=0)
    assert np.ptp(mean) > 100


def test_cos_depth_weighting(ctx):
    s = _scene((64, 64, 64), (160, 120), seed=7)
    v, u = np.mgrid[0:120, 0:160]
    s["depth"] = (1.1 + 0.002 * u + 0.001 * v).astype(np.float32)  # a slanted plane
    s["depth"][50:60, 70:90] = 0.0
    vol = TSDFVolume((64, 64, 64), s["voxel"], s["origin"], 0.06, MAX_WEIGHT)
    vol.integrate(s["depth"], s["intr"], s["T"], weighting="cos_depth")
    _, w, r = _compare(vol, s, np.ones((64,) * 3, np.float32), np.zeros((64,) * 3, np.float32), "cos_depth")
    observed = w[w > 0]
    assert observed.size > 1000 and observed.max() < 0.95  # cos θ < 1 and depth > 1 m shrink every weight


def test_cos_depth_fronto_parallel_at_one_metre_weighs_one():
    intr = Intrinsics(9, 9, 100.0, 100.0, 4.0, 4.0)
    w = ref.cos_depth_weights(np.ones((9, 9), np.float32), intr)
    assert w[4, 4] == pytest.approx(1.0, abs=1e-12)
    assert w[0, 4] == 0.0 and 0.99 < w[1, 1] < 1.0  # border skipped; off-axis rays see cos θ < 1
