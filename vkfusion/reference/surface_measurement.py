"""Reference for surface measurement (shaders/depth_convert, bilateral_filter, depth_pyramid,
vertex_normal_maps). Depth maps are (H, W) float32 metres with 0 = invalid; vertex and normal maps
are (H, W, 4) float32 with w = 1 valid and (0, 0, 0, 0) invalid, as in shaders/include/maps.glsl.
"""
from __future__ import annotations

import numpy as np

from ..camera import Intrinsics


def depth_convert(raw: np.ndarray, depth_scale: float, depth_min_m: float, depth_max_m: float) -> np.ndarray:
    """(H, W) uint16 raw units -> (H, W) float32 metres: raw * float32(1 / depth_scale), set to 0
    where the result lies outside [depth_min_m, depth_max_m] (raw 0 gives 0 either way)."""
    inv_scale = np.float32(1.0) / np.float32(depth_scale)
    d = raw.astype(np.float32) * inv_scale
    valid = (d >= np.float32(depth_min_m)) & (d <= np.float32(depth_max_m))
    return np.where(valid, d, np.float32(0.0)).astype(np.float32)


def bilateral_filter(depth_m: np.ndarray, sigma_space_px: float, sigma_depth_m: float, radius_px: int) -> np.ndarray:
    """Bilateral filter (KinectFusion eq. 2) in float64, returned as float32.

    out(p) = sum_q w d(q) / sum_q w over valid q (d > 0) in the (2r+1)^2 window clipped to the
    image, w = exp(-|p - q|^2 / (2 sigma_space^2) - (d(p) - d(q))^2 / (2 sigma_depth^2)).
    Invalid pixels stay 0.
    """
    d = depth_m.astype(np.float64)
    h, w = d.shape
    r = int(radius_px)
    padded = np.zeros((h + 2 * r, w + 2 * r))
    padded[r:r + h, r:r + w] = d
    sum_w = np.zeros_like(d)
    sum_wd = np.zeros_like(d)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            q = padded[r + dy:r + dy + h, r + dx:r + dx + w]
            wgt = np.exp(-(dx * dx + dy * dy) / (2.0 * sigma_space_px**2) - (q - d) ** 2 / (2.0 * sigma_depth_m**2))
            wgt = np.where(q > 0.0, wgt, 0.0)
            sum_w += wgt
            sum_wd += wgt * q
    out = np.where(d > 0.0, sum_wd / np.where(sum_w > 0.0, sum_w, 1.0), 0.0)
    return out.astype(np.float32)


def pyramid_down(depth_m: np.ndarray, max_diff_m: float) -> np.ndarray:
    """One pyramid step: (H, W) -> (H // 2, W // 2) float32, a 2x2 block average that respects edges.

    The nearest valid pixel of the block (smallest depth > 0) is the reference, and the output is
    the float32 mean of the valid pixels within max_diff_m of it (KinFu uses 3 sigma_depth),
    summed in the order (0,0), (1,0), (0,1), (1,1) as (du, dv); 0 when the block has no valid
    pixel. The four pixels are treated alike: across a depth edge the near side wins wherever it is.
    """
    h, w = depth_m.shape[0] // 2, depth_m.shape[1] // 2
    d = depth_m[:2 * h, :2 * w].astype(np.float32)
    block = [d[0::2, 0::2], d[0::2, 1::2], d[1::2, 0::2], d[1::2, 1::2]]
    ref = np.full((h, w), np.inf, np.float32)
    for b in block:
        ref = np.where(b > 0.0, np.minimum(ref, b), ref)
    total = np.zeros((h, w), np.float32)
    count = np.zeros((h, w), np.float32)
    for b in block:
        use = (b > 0.0) & (b - ref <= np.float32(max_diff_m))
        total = total + np.where(use, b, np.float32(0.0))
        count = count + use.astype(np.float32)
    return np.where(count > 0, total / np.where(count > 0, count, 1), 0).astype(np.float32)


def vertex_map(depth_m: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(H, W) depth -> (H, W, 4) float32 camera-frame vertices ((u - cx) z / fx, (v - cy) z / fy, z, 1),
    computed in float64; (0, 0, 0, 0) where depth is 0."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    z = depth_m.astype(np.float64)
    out = np.stack([(u - intrinsics.cx) * z / intrinsics.fx, (v - intrinsics.cy) * z / intrinsics.fy, z, np.ones_like(z)], -1)
    return np.where((z > 0.0)[..., None], out, 0.0).astype(np.float32)


def normal_map(vertices: np.ndarray) -> np.ndarray:
    """(H, W, 4) vertices -> (H, W, 4) float32 unit normals, in float64, by central differences:
    n = normalize((V(u+1, v) - V(u-1, v)) x (V(u, v+1) - V(u, v-1))), negated where n . V > 0
    (faces the camera); (0, 0, 0, 0) on the first and last row and column, where any of the four
    neighbours or the vertex itself is invalid (w != 1) or the cross product is zero."""
    vtx = vertices.astype(np.float64)
    h, w = vtx.shape[:2]
    out = np.zeros((h, w, 4))
    if h < 3 or w < 3:
        return out.astype(np.float32)
    c, left, right = vtx[1:-1, 1:-1], vtx[1:-1, :-2], vtx[1:-1, 2:]
    up, down = vtx[:-2, 1:-1], vtx[2:, 1:-1]
    n = np.cross(right[..., :3] - left[..., :3], down[..., :3] - up[..., :3])
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    valid = length[..., 0] > 0.0
    for x in (c, left, right, up, down):
        valid &= x[..., 3] == 1.0
    n = n / np.where(length > 0.0, length, 1.0)
    n = np.where((np.sum(n * c[..., :3], -1) > 0.0)[..., None], -n, n)
    out[1:-1, 1:-1, :3] = np.where(valid[..., None], n, 0.0)
    out[1:-1, 1:-1, 3] = valid
    return out.astype(np.float32)


def surface_measurement(depth_m: np.ndarray, intrinsics: Intrinsics, levels: int, sigma_space_px: float,
                        sigma_depth_m: float, radius_px: int, filter_level: int = 0) -> list[dict[str, np.ndarray]]:
    """The whole stage: per level {"depth_m", "vertex_map", "normal_map"} as the GPU lays them out.

    The bilateral filter runs at level filter_level with the window scaled like the pixels
    (sigma_space_px / 2^filter_level, radius ceil(radius_px / 2^filter_level)); the levels below it
    are the unfiltered pyramid (pyramid_down of the raw depth)."""
    depth = depth_m
    out = []
    for level in range(levels):
        if level > 0:
            depth = pyramid_down(depth, 3.0 * sigma_depth_m)
        if level == filter_level:
            radius = -(-radius_px // 2 ** level)
            depth = bilateral_filter(depth, sigma_space_px / 2.0 ** level, sigma_depth_m, radius)
        vertices = vertex_map(depth, intrinsics.scaled(level))
        out.append({"depth_m": depth, "vertex_map": vertices, "normal_map": normal_map(vertices)})
    return out


def smooth_scene_depth_m(height: int, width: int, seed: int = 0, hole_fraction: float = 0.05,
                         noise_m: float = 0.004) -> np.ndarray:
    """A test scene: (height, width) float32 metres, smooth waves between ~0.6 and ~2.6 m, a 0.5 m
    step (a depth discontinuity) right of 60 % of the width, Gaussian noise and random holes (0)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    x, y = u / max(width, 1), v / max(height, 1)
    d = 1.3 + 0.4 * np.sin(2.0 * np.pi * 1.3 * x) + 0.3 * np.cos(2.0 * np.pi * 0.9 * y) + 0.5 * (x > 0.6)
    d += rng.normal(0.0, noise_m, d.shape)
    d[rng.random(d.shape) < hole_fraction] = 0.0
    return d.astype(np.float32)
