"""numpy reference of TSDF integration (shaders/tsdf_integrate.comp, tsdf_brick_mark.comp,
tsdf_brick_compact.comp) and of the brick occupancy flags (shaders/include/tsdf_voxel.glsl).

Voxel arrays are (X, Y, Z) indexed [i, j, k]; voxel (i, j, k) has its centre at
origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_size_m. Geometry is evaluated in float64.
"""
from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from ..camera import Intrinsics
from ..se3 import inverse

COLOR_WEIGHT_SCALE = 8.0  # colour weight is stored in the alpha byte in units of 1/8
AMBIGUOUS_PIXEL = 1e-3  # projections this close to a pixel boundary may round either way on the GPU
AMBIGUOUS_METRES = 1e-5  # sdf this close to -truncation or +truncation may fall either side


class IntegrateResult(NamedTuple):
    tsdf: np.ndarray  # (X, Y, Z) float32 in [-1, 1]
    weight: np.ndarray  # (X, Y, Z) float32 in [0, max_weight]
    color: Optional[np.ndarray]  # (X, Y, Z, 3) float32 in [0, 255], or None
    color_weight: Optional[np.ndarray]  # (X, Y, Z) float32, or None
    ambiguous: np.ndarray  # (X, Y, Z) bool: float32 rounding on the GPU may legitimately differ here
    updated: np.ndarray  # (X, Y, Z) bool: voxels the rule averaged


BRICK_SIZE = 8  # voxels per brick edge


def brick_resolution(resolution) -> tuple[int, int, int]:
    """Bricks per axis: ceil(resolution / 8)."""
    return tuple(-(-int(n) // BRICK_SIZE) for n in resolution)


def bricks_of(mask: np.ndarray) -> np.ndarray:
    """(X, Y, Z) bool voxel mask -> (BX, BY, BZ) bool: bricks holding at least one True voxel."""
    B = brick_resolution(mask.shape)
    padded = np.zeros(tuple(b * BRICK_SIZE for b in B), bool)
    padded[:mask.shape[0], :mask.shape[1], :mask.shape[2]] = mask
    return padded.reshape(B[0], BRICK_SIZE, B[1], BRICK_SIZE, B[2], BRICK_SIZE).any(axis=(1, 3, 5))


def brick_occupancy(weight: np.ndarray) -> np.ndarray:
    """(BX, BY, BZ) bool occupancy flags: bricks with a voxel of weight > 0."""
    return bricks_of(weight > 0)


def brick_linear_index(bricks: np.ndarray) -> np.ndarray:
    """(BX, BY, BZ) bool -> sorted linear brick indices bx + BX * (by + BY * bz) of the True ones."""
    bx, by, bz = np.nonzero(bricks)
    BX, BY, _ = bricks.shape
    return np.sort(bx + BX * (by + BY * bz))


def voxel_centres(resolution, origin_m, voxel_size_m) -> np.ndarray:
    """(X, Y, Z, 3) float64 world centres of every voxel."""
    axes = [(np.arange(n) + 0.5) * voxel_size_m + o for n, o in zip(resolution, origin_m)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def cos_depth_weights(depth_m: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(H, W) |cos θ| / depth per pixel; 0 at the border, next to invalid depth and where invalid."""
    H, W = depth_m.shape
    d = depth_m.astype(np.float64)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    P = np.stack([(u - intr.cx) * d / intr.fx, (v - intr.cy) * d / intr.fy, d], axis=-1)
    out = np.zeros((H, W))
    if H < 3 or W < 3:
        return out
    dx = P[1:-1, 2:] - P[1:-1, :-2]
    dy = P[2:, 1:-1] - P[:-2, 1:-1]
    n = np.cross(dx, dy)
    ray = P[1:-1, 1:-1]
    centre = d[1:-1, 1:-1]
    ok = (np.minimum.reduce([d[1:-1, 2:], d[1:-1, :-2], d[2:, 1:-1], d[:-2, 1:-1]]) > 0) & (centre > 0)
    length = np.linalg.norm(n, axis=-1) * np.linalg.norm(ray, axis=-1)
    ok &= length > 0
    cos = np.abs(np.sum(n * ray, axis=-1)) / np.where(ok, length, 1.0)
    out[1:-1, 1:-1] = np.where(ok, cos / np.where(ok, centre, 1.0), 0.0)
    return out


def _project(p_c: np.ndarray, intr: Intrinsics, depth_m: np.ndarray):
    """Nearest pixel of camera points, its depth, and a mask of points near a rounding boundary."""
    H, W = depth_m.shape
    z = p_c[..., 2]
    safe_z = np.where(z > 0, z, 1.0)
    u = intr.fx * p_c[..., 0] / safe_z + intr.cx
    v = intr.fy * p_c[..., 1] / safe_z + intr.cy
    ui, vi = np.floor(u + 0.5), np.floor(v + 0.5)
    inside = (z > 0) & (ui >= 0) & (ui < W) & (vi >= 0) & (vi < H)
    ui = np.where(inside, ui, 0).astype(np.int64)
    vi = np.where(inside, vi, 0).astype(np.int64)
    near_edge = lambda x: np.abs(x + 0.5 - np.round(x + 0.5)) < AMBIGUOUS_PIXEL  # noqa: E731
    ambiguous = near_edge(u) | near_edge(v) | (np.abs(z) < 1e-6)
    return inside, vi, ui, ambiguous


def integrate(
    tsdf: np.ndarray,
    weight: np.ndarray,
    depth_m: np.ndarray,
    intr: Intrinsics,
    T_world_cam: np.ndarray,
    origin_m,
    voxel_size_m: float,
    truncation_m: float,
    max_weight: float,
    weighting: str = "constant",
    color: Optional[np.ndarray] = None,
    color_weight: Optional[np.ndarray] = None,
    color_image: Optional[np.ndarray] = None,
) -> IntegrateResult:
    """One projective narrow-band integration (unquantised): sdf = depth(nearest pixel) - z_cam;
    only voxels with -truncation_m <= sdf <= truncation_m are averaged, with tsdf_obs =
    sdf / truncation_m (free space beyond the band is not carved). Colour (0..255 floats, weight
    capped at min(max_weight, 255 / 8)) is averaged into the same voxels. `updated` in the result
    marks the voxels the rule changed."""
    p_c = voxel_centres(tsdf.shape, origin_m, voxel_size_m) @ inverse(T_world_cam)[:3, :3].T
    p_c += inverse(T_world_cam)[:3, 3]
    inside, vi, ui, ambiguous = _project(p_c, intr, depth_m)
    d = depth_m[vi, ui].astype(np.float64)
    sdf = d - p_c[..., 2]
    w_img = cos_depth_weights(depth_m, intr) if weighting == "cos_depth" else np.ones(depth_m.shape)
    w_obs = w_img[vi, ui]
    update = inside & (d > 0) & (np.abs(sdf) <= truncation_m) & (w_obs > 0)
    ambiguous |= inside & (d > 0) & (np.abs(np.abs(sdf) - truncation_m) < AMBIGUOUS_METRES)
    w = weight.astype(np.float64)
    t_obs = sdf / truncation_m
    new_t = np.where(update, (w * tsdf + w_obs * t_obs) / np.where(update, w + w_obs, 1.0), tsdf)
    new_w = np.where(update, np.minimum(w + w_obs, max_weight), w)
    out_c = out_cw = None
    if color is not None and color_image is not None:
        band = update
        cw = color_weight.astype(np.float64)
        c_obs = color_image[vi, ui].astype(np.float64)
        denom = np.where(band, cw + w_obs, 1.0)[..., None]
        out_c = np.where(band[..., None], (cw[..., None] * color + w_obs[..., None] * c_obs) / denom, color)
        cap = min(max_weight, 255.0 / COLOR_WEIGHT_SCALE)
        out_cw = np.where(band, np.minimum(cw + w_obs, cap), cw).astype(np.float32)
        out_c = out_c.astype(np.float32)
    elif color is not None:
        out_c, out_cw = color.astype(np.float32), color_weight.astype(np.float32)
    return IntegrateResult(new_t.astype(np.float32), new_w.astype(np.float32), out_c, out_cw, ambiguous, update)
