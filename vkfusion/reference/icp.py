"""References for the ICP kernels (shaders/icp_reduce*.comp, icp_downsample.comp, icp_transform.comp);
the intensity maps of the photometric term are in vkfusion.reference.icp_intensity.

Maps are (H, W, 4) float32 in the GPU layout: xyz plus w = 1 valid, w = 0 (and xyz = 0) invalid.
Sums are computed in float64; the term layout is that of shaders/include/icp_terms.glsl.
"""
from __future__ import annotations

import numpy as np

ICP_TERMS = 32
UPPER = np.triu_indices(6)


def _valid(m: np.ndarray) -> np.ndarray:
    return m[..., 3] == 1.0


def _apply(T: np.ndarray, p: np.ndarray, w: float) -> np.ndarray:
    return p @ T[:3, :3].T + (w * T[:3, 3] if w else 0.0)


def associate(live_vertex, live_normal, model_vertex, model_normal, T_world_cam_est, T_world_cam_model,
              intrinsics, distance_threshold_m, angle_threshold_deg, model_shift=0):
    """Projective association: nearest pixel q = floor(project(T_model^-1 v_w) + 0.5) (clamped to
    the image) of live points inside [-0.5, W - 0.5) x [-0.5, H - 0.5) with z > 0, W x H the live
    size and `intrinsics` the live level's. The model maps are `model_shift` pyramid levels coarser
    (max(1, H >> s) x max(1, W >> s)); q >> s (clamped) is the associated model pixel, the nearest
    one under Intrinsics.scaled. Returns (valid_live, inlier, v_w, n_w, v_model, n_model), all
    flattened to (N,) / (N, 3) float64; the model arrays hold the associated model pixel (zeros
    where none)."""
    h, w = live_vertex.shape[:2]
    mh, mw = max(1, h >> model_shift), max(1, w >> model_shift)
    if model_vertex.shape[:2] != (mh, mw) or model_normal.shape[:2] != (mh, mw):
        raise ValueError(f"model maps must be {mh}x{mw} for live {h}x{w} and model_shift {model_shift}, got "
                         f"{model_vertex.shape[:2]} and {model_normal.shape[:2]}")
    vc = live_vertex.reshape(-1, 4).astype(np.float64)
    nc = live_normal.reshape(-1, 4).astype(np.float64)
    valid_live = _valid(vc) & _valid(nc)
    v_w = _apply(T_world_cam_est, vc[:, :3], 1.0)
    n_w = _apply(T_world_cam_est, nc[:, :3], 0.0)
    T_model_inv = np.linalg.inv(T_world_cam_model)
    p = _apply(T_model_inv, v_w, 1.0)
    fx, fy, cx, cy = (float(x) for x in intrinsics)
    with np.errstate(divide="ignore", invalid="ignore"):
        px = fx * p[:, 0] / p[:, 2] + cx
        py = fy * p[:, 1] / p[:, 2] + cy
        inside = valid_live & (p[:, 2] > 0) & (px >= -0.5) & (py >= -0.5) & (px < w - 0.5) & (py < h - 0.5)
    u = np.minimum(np.floor(np.where(inside, px, 0) + 0.5), w - 1).astype(np.int64)
    v = np.minimum(np.floor(np.where(inside, py, 0) + 0.5), h - 1).astype(np.int64)
    u, v = np.minimum(u >> model_shift, mw - 1), np.minimum(v >> model_shift, mh - 1)
    j = np.where(inside, v * mw + u, 0)
    vm = model_vertex.reshape(-1, 4)[j].astype(np.float64)
    nm = model_normal.reshape(-1, 4)[j].astype(np.float64)
    ok = inside & _valid(vm) & _valid(nm)
    d = v_w - vm[:, :3]
    cos_min = np.cos(np.deg2rad(angle_threshold_deg))
    ok &= (np.sum(d * d, axis=1) <= distance_threshold_m**2) & (np.sum(n_w * nm[:, :3], axis=1) >= cos_min)
    return valid_live, ok, v_w, n_w, vm[:, :3], nm[:, :3]


SIGMA_LATERAL_RAD = 0.8 / 585.0  # lateral depth noise: 0.8 px at the Kinect's 585 px focal length


def noise_weight(p_cam: np.ndarray, n_cam: np.ndarray) -> np.ndarray:
    """(N,) float64 weight sigma(1 m)^2 / var(r) of point-to-plane residuals r, for (N, 3) live
    camera points p (metres, z > 0) and model normals n rotated into the live camera frame.

    var(r) = sigma_z^2 (n . p / z)^2 + sigma_l^2 (n_x^2 + n_y^2): the axial noise
    sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2 m moves p along its ray p / z, the lateral noise
    sigma_l = SIGMA_LATERAL_RAD z across the optical axis (Nguyen et al. 2012). A surface facing the
    camera 1 m ahead weighs 1; var(r) is floored at 1e-12 m^2."""
    p = np.asarray(p_cam, np.float64).reshape(-1, 3)
    n = np.asarray(n_cam, np.float64).reshape(-1, 3)
    zs = np.maximum(p[:, 2] - 0.4, 0.0)
    sigma_z = 0.0012 + 0.0019 * zs * zs
    sigma_l = SIGMA_LATERAL_RAD * p[:, 2]
    along = np.sum(n * p, axis=1) / p[:, 2]
    var = (sigma_z * along) ** 2 + sigma_l**2 * np.sum(n[:, :2] ** 2, axis=1)
    return 0.001884**2 / np.maximum(var, 1e-12)


def photometric_terms(v_w, inlier, live_intensity, reference, T_world_cam_reference, intrinsics,
                      max_intensity_difference, centre=None):
    """The photometric term of the inliers (shaders/include/icp_terms.glsl): (use (N,) bool,
    r_I (M,), J_I (M, 6)) for the M used pixels, float64 (huber_weights gives their kernel's weights).

    v_w: (N, 3) live points in world; inlier: (N,) point-to-plane inliers; live_intensity: (H, W)
    intensity of the live level; reference: (H, W, 4) (I, dI/du, dI/dv, 1) of the same size
    (icp_intensity_gradient), seen from T_world_cam_reference. A used pixel projects into the
    reference camera at q with floor(q) in [0, W - 2] x [0, H - 2]; r_I = bilinear I_ref(q) - I_live
    and |r_I| <= max_intensity_difference. J_I = [(v_w - c) x a, a], a = R_ref^T J_pi(p)^T grad I_ref(q),
    c = centre (3,) world: the model camera's centre the rotation is taken about (default the
    reference camera's).
    """
    h, w = live_intensity.shape
    T_ref = np.asarray(T_world_cam_reference, np.float64)
    c = T_ref[:3, 3] if centre is None else np.asarray(centre, np.float64)
    p = (v_w - T_ref[:3, 3]) @ T_ref[:3, :3]
    fx, fy, cx, cy = (float(x) for x in intrinsics)
    with np.errstate(divide="ignore", invalid="ignore"):
        qx, qy = fx * p[:, 0] / p[:, 2] + cx, fy * p[:, 1] / p[:, 2] + cy
        x0, y0 = np.floor(qx), np.floor(qy)
        use = inlier & (p[:, 2] > 0) & (x0 >= 0) & (y0 >= 0) & (x0 + 1 < w) & (y0 + 1 < h)
    x0, y0 = x0[use].astype(np.int64), y0[use].astype(np.int64)
    fu, fv = (qx[use] - x0)[:, None], (qy[use] - y0)[:, None]
    ref = np.asarray(reference, np.float64)
    top = ref[y0, x0] * (1 - fu) + ref[y0, x0 + 1] * fu
    bottom = ref[y0 + 1, x0] * (1 - fu) + ref[y0 + 1, x0 + 1] * fu
    sample = top * (1 - fv) + bottom * fv
    r = sample[:, 0] - np.asarray(live_intensity, np.float64).reshape(-1)[use]
    keep = np.abs(r) <= max_intensity_difference
    idx = np.flatnonzero(use)
    use[idx[~keep]] = False
    r, sample, pu = r[keep], sample[keep], p[use]
    gu, gv, z = sample[:, 1], sample[:, 2], pu[:, 2]
    jp = np.stack([fx * gu / z, fy * gv / z, -(fx * gu * pu[:, 0] + fy * gv * pu[:, 1]) / z**2], axis=1)
    a = jp @ T_ref[:3, :3].T
    J = np.concatenate([np.cross(v_w[use] - c, a), a], axis=1)
    return use, r, J


def huber_weights(r: np.ndarray, huber: float) -> np.ndarray:
    """(M,) Huber kernel weights min(1, huber / |r|) of residuals r (M,)."""
    return np.minimum(1.0, huber / np.maximum(np.abs(r), 1e-12))


def icp_reduce(live_vertex, live_normal, model_vertex, model_normal, T_world_cam_est, T_world_cam_model,
               intrinsics, distance_threshold_m, angle_threshold_deg, noise_weights=True,
               model_shift=0, live_intensity=None, reference=None, photometric_weight_m=0.0,
               max_intensity_difference=1.0, T_world_cam_reference=None, intensity_huber=1.0) -> np.ndarray:
    """The 32 reduction terms (float64): J^T W J upper triangle (21), J^T W r (6), sum r^2
    (unweighted), inliers, valid live, sum r_I^2, photometric pixels.

    live_*: (H, W, 4) camera frame; model_*: world frame, (H, W, 4) or `model_shift` levels
    coarser (see associate); poses (4, 4); intrinsics (fx, fy, cx, cy) of the live level. r = n_model . (v_w - v_model), J = [((v_w - c) x n_model), n_model]
    with c the model camera centre (world); W = noise_weight(live camera point, model normal in the
    live camera frame) or 1 without noise_weights. With live_intensity and reference (see
    photometric_terms; seen from T_world_cam_reference, default T_world_cam_model) the photometric
    term adds photometric_weight_m^2 J_I^T H J_I and photometric_weight_m^2 J_I^T H r_I, H the
    Huber weights at intensity_huber (huber_weights).
    """
    valid_live, ok, v_w, _, vm, nm = associate(live_vertex, live_normal, model_vertex, model_normal,
                                               T_world_cam_est, T_world_cam_model, intrinsics,
                                               distance_threshold_m, angle_threshold_deg, model_shift)
    c = np.asarray(T_world_cam_model, np.float64)[:3, 3]
    p_cam = np.asarray(live_vertex, np.float64).reshape(-1, 4)[ok, :3]
    v_w, vm, nm = v_w[ok], vm[ok], nm[ok]
    r = np.sum(nm * (v_w - vm), axis=1)
    J = np.concatenate([np.cross(v_w - c, nm), nm], axis=1)
    w = noise_weight(p_cam, nm @ np.asarray(T_world_cam_est, np.float64)[:3, :3]) if noise_weights else np.ones(len(r))
    out = np.zeros(ICP_TERMS)
    A, b = J.T @ (w[:, None] * J), J.T @ (w * r)
    if live_intensity is not None:
        v_all = _apply(T_world_cam_est, np.asarray(live_vertex, np.float64).reshape(-1, 4)[:, :3], 1.0)
        T_ref = T_world_cam_model if T_world_cam_reference is None else T_world_cam_reference
        _, r_i, J_i = photometric_terms(v_all, ok, live_intensity, reference, T_ref, intrinsics,
                                        max_intensity_difference, centre=c)
        h = photometric_weight_m**2 * huber_weights(r_i, intensity_huber)
        A = A + J_i.T @ (h[:, None] * J_i)
        b = b + J_i.T @ (h * r_i)
        out[30], out[31] = r_i @ r_i, len(r_i)
    out[:21] = A[UPPER]
    out[21:27] = b
    out[27] = r @ r
    out[28] = ok.sum()
    out[29] = valid_live.sum()
    return out


def icp_downsample(vertex: np.ndarray, normal: np.ndarray, max_spread_m: float):
    """Halve a (H, W, 4) vertex/normal pair to (max(1, H//2), max(1, W//2), 4) float32.

    Output (u, v) takes source pixels (2u..2u+1, 2v..2v+1) clamped to the image; valid iff all four
    are valid, each vertex is within max_spread_m of their mean and |sum of normals| >= 0.5; then
    vertex = mean, normal = sum / |sum|.
    """
    h, w = vertex.shape[:2]
    dh, dw = max(1, h // 2), max(1, w // 2)
    ys = [np.minimum(2 * np.arange(dh) + k // 2, h - 1)[:, None] for k in range(4)]
    xs = [np.minimum(2 * np.arange(dw) + k % 2, w - 1)[None, :] for k in range(4)]
    vs = np.stack([vertex[y, x] for y, x in zip(ys, xs)]).astype(np.float64)
    ns = np.stack([normal[y, x] for y, x in zip(ys, xs)]).astype(np.float64)
    mean = vs[..., :3].mean(axis=0)
    n_sum = ns[..., :3].sum(axis=0)
    n_len = np.linalg.norm(n_sum, axis=-1)
    ok = np.all(vs[..., 3] == 1.0, axis=0) & np.all(ns[..., 3] == 1.0, axis=0)
    ok &= np.all(np.linalg.norm(vs[..., :3] - mean, axis=-1) <= max_spread_m, axis=0) & (n_len >= 0.5)
    out_v = np.zeros((dh, dw, 4), np.float32)
    out_n = np.zeros((dh, dw, 4), np.float32)
    out_v[ok] = np.concatenate([mean[ok], np.ones((ok.sum(), 1))], axis=1)
    out_n[ok] = np.concatenate([n_sum[ok] / n_len[ok, None], np.ones((ok.sum(), 1))], axis=1)
    return out_v, out_n


def icp_transform(vertex: np.ndarray, normal: np.ndarray, T: np.ndarray):
    """Apply the rigid (4, 4) T to a (..., 4) vertex/normal pair; invalid pixels (either) become 0."""
    T = np.asarray(T, np.float64)
    ok = _valid(vertex) & _valid(normal)
    out_v = np.zeros(vertex.shape, np.float32)
    out_n = np.zeros(normal.shape, np.float32)
    out_v[ok, :3] = _apply(T, vertex[ok, :3].astype(np.float64), 1.0)
    out_n[ok, :3] = _apply(T, normal[ok, :3].astype(np.float64), 0.0)
    out_v[ok, 3] = 1.0
    out_n[ok, 3] = 1.0
    return out_v, out_n
