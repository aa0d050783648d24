"""numpy reference of TSDF integration (shaders/tsdf_integrate.comp, tsdf_brick_mark.comp,
tsdf_brick_compact.comp, shaders/include/tsdf_update.glsl, view_front.glsl) and of the brick
occupancy flags (shaders/include/tsdf_voxel.glsl).

Voxel arrays are (X, Y, Z) indexed [i, j, k]; voxel (i, j, k) has its centre at
origin_m + (i + 0.5, j + 0.5, k + 0.5) * voxel_size_m. Geometry is evaluated in float64.

The integration rule (both maps): a frame lists the bricks (8^3 voxels) its truncation band can
reach (`mark_bricks`, conservative) and the stored bricks its free space reaches (`view_front`);
every voxel of a listed brick whose centre projects to a valid pixel with sdf = depth - z_cam >=
-truncation is averaged with tsdf_obs = min(sdf / truncation, 1), except that near the band
(truncation < sdf <= FREE_SPACE_GATE_TRUNCATIONS truncations) the +1 only goes into voxels whose
stored TSDF is at least FREE_SPACE_MIN_TSDF; colour only where |sdf| <= truncation.
"""
from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from ..camera import Intrinsics
from ..se3 import inverse

COLOR_WEIGHT_SCALE = 8.0  # colour weight is stored in the alpha byte in units of 1/8
AMBIGUOUS_PIXEL = 1e-3  # projections this close to a pixel boundary may round either way on the GPU
AMBIGUOUS_METRES = 1e-5  # sdf this close to -truncation or +truncation may fall either side
FREE_SPACE_MIN_TSDF = 0.5  # a +1 free-space observation near the band only updates voxels whose TSDF is at or above this
FREE_SPACE_GATE_TRUNCATIONS = 2.5  # ... near the band: sdf up to this many truncations
AMBIGUOUS_TSDF = 1e-4  # stored TSDF this close to FREE_SPACE_MIN_TSDF may fall either side (snorm16)
PIXEL_MARGIN = 0.51  # brick marking: pieces are dilated by this many pixels (tsdf_brick_mark.comp)
VOXEL_MARGIN = 0.01  # ... and their world boxes by this many voxels
AMBIGUOUS_VOXELS = 0.005  # box faces this close to a brick face may mark it or not on the GPU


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


class MarkedBricks(NamedTuple):
    """Brick coordinates (N, 3) int64 (bx, by, bz), sorted, that a frame marks: `sure` are marked on
    any device, `maybe` (a superset of sure) may be marked where float32 rounding decides."""

    sure: np.ndarray
    maybe: np.ndarray


def _piece_boxes(depth_m: np.ndarray, truncation_m: float):
    """Frustum pieces of tsdf_brick_mark: per 2x2 pixel block, one piece over the block when its
    valid depths lie within one truncation of each other, else one per valid pixel.
    -> (uv_lo (P, 2), uv_hi (P, 2), z (P, 2)) pixel-centre ranges and camera-z ranges."""
    H, W = depth_m.shape
    d = np.where(depth_m > 0, depth_m, 0.0).astype(np.float64)
    dz = truncation_m * 1.001 + 1e-6
    lo, hi, zs = [], [], []
    for y0 in range(0, H, 2):
        for x0 in range(0, W, 2):
            x1, y1 = min(x0 + 1, W - 1), min(y0 + 1, H - 1)
            px = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
            ds = [d[y, x] for x, y in px]
            valid = [v for v in ds if v > 0]
            if not valid:
                continue
            if max(valid) - min(valid) <= truncation_m:
                lo.append((x0, y0)), hi.append((x1, y1))
                zs.append((max(min(valid) - dz, 0.0), max(valid) + dz))
                continue
            for (x, y), v in zip(px, ds):
                if v > 0:
                    lo.append((x, y)), hi.append((x, y)), zs.append((max(v - dz, 0.0), v + dz))
    as_array = lambda a: np.array(a, np.float64).reshape(-1, 2)  # noqa: E731
    return as_array(lo), as_array(hi), as_array(zs)


def _brick_ranges(g_lo: np.ndarray, g_hi: np.ndarray, margin: float, resolution) -> tuple[np.ndarray, np.ndarray]:
    """Brick index ranges [b0, b1] (inclusive) of voxel-index boxes dilated by `margin` voxels,
    clamped to the volume (resolution) or unbounded (None); empty where b0 > b1."""
    lo, hi = g_lo - margin, g_hi + margin
    if resolution is None:
        return np.floor(lo).astype(np.int64) >> 3, np.floor(hi).astype(np.int64) >> 3
    top = np.asarray(resolution, np.float64) - 1
    outside = np.any(g_lo > top + VOXEL_MARGIN, axis=1) | np.any(g_hi < -VOXEL_MARGIN, axis=1)
    b0 = np.clip(lo, 0, top).astype(np.int64) >> 3
    b1 = np.clip(hi, 0, top).astype(np.int64) >> 3
    b1[outside] = b0[outside] - 1
    return b0, b1


def _bricks_in_ranges(b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    out = [np.stack(np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 3)
           for lo, hi in zip(b0, b1) if np.all(hi >= lo)]
    if not out:
        return np.zeros((0, 3), np.int64)
    return np.unique(np.concatenate(out), axis=0)


def mark_bricks(depth_m: np.ndarray, intr: Intrinsics, T_world_cam: np.ndarray, origin_m, voxel_size_m: float,
                truncation_m: float, resolution=None) -> MarkedBricks:
    """Bricks of 8^3 voxels that tsdf_brick_mark (dense, `resolution` = the volume's) or
    block_request (sparse, resolution None: unbounded, origin_m = the world origin) marks for one
    depth image: every brick holding a voxel centre inside the world box of a frustum piece
    (`_piece_boxes`, pixel squares dilated by PIXEL_MARGIN) dilated by VOXEL_MARGIN voxels."""
    uv_lo, uv_hi, z = _piece_boxes(np.asarray(depth_m), truncation_m)
    if len(z) == 0:
        empty = np.zeros((0, 3), np.int64)
        return MarkedBricks(empty, empty)
    T = np.asarray(T_world_cam, np.float64)
    g = []
    for c in range(8):
        u = uv_hi[:, 0] + PIXEL_MARGIN if c & 1 else uv_lo[:, 0] - PIXEL_MARGIN
        v = uv_hi[:, 1] + PIXEL_MARGIN if c & 2 else uv_lo[:, 1] - PIXEL_MARGIN
        zc = z[:, c >> 2]
        p_c = np.stack([(u - intr.cx) * zc / intr.fx, (v - intr.cy) * zc / intr.fy, zc], -1)
        p_w = p_c @ T[:3, :3].T + T[:3, 3]
        g.append((p_w - np.asarray(origin_m, np.float64)) / voxel_size_m - 0.5)
    g = np.stack(g)
    g_lo, g_hi = g.min(axis=0), g.max(axis=0)
    sure = _bricks_in_ranges(*_brick_ranges(g_lo, g_hi, VOXEL_MARGIN - AMBIGUOUS_VOXELS, resolution))
    maybe = _bricks_in_ranges(*_brick_ranges(g_lo, g_hi, VOXEL_MARGIN + AMBIGUOUS_VOXELS, resolution))
    return MarkedBricks(sure, maybe)


def brick_mask(bricks: np.ndarray, resolution) -> np.ndarray:
    """(X, Y, Z) bool: voxels of the listed bricks ((N, 3) brick coordinates)."""
    B = brick_resolution(resolution)
    m = np.zeros(B, bool)
    if len(bricks):
        m[bricks[:, 0], bricks[:, 1], bricks[:, 2]] = True
    full = np.repeat(np.repeat(np.repeat(m, BRICK_SIZE, 0), BRICK_SIZE, 1), BRICK_SIZE, 2)
    return full[:resolution[0], :resolution[1], :resolution[2]]


def _near_rounding(x: np.ndarray) -> np.ndarray:
    """Pixel coordinates this close to a rounding boundary (floor(x + 0.5)) may round either way
    on the GPU."""
    return np.abs(x + 0.5 - np.round(x + 0.5)) < AMBIGUOUS_PIXEL


def view_front(centres_c: np.ndarray, radius_m: float, depth_m: np.ndarray, intr: Intrinsics
               ) -> tuple[np.ndarray, np.ndarray]:
    """Which boxes (centres (N, 3) in the camera frame, half diagonal radius_m) lie partly in
    front of the measured surface (shaders/include/view_front.glsl): the centre has z > 0, its
    nearest pixel lies within h = floor(fx r / z) pixels of the image, and the largest valid
    depth d of that pixel clamped to the image and of the four pixels h // 2 from it along x and y
    (clamped) has z - r < d.
    -> (in_front (N,) bool, ambiguous (N,) bool: float32 rounding may decide otherwise)."""
    H, W = depth_m.shape
    c = np.asarray(centres_c, np.float64).reshape(-1, 3)
    z = c[:, 2]
    safe_z = np.where(z > 0, z, 1.0)
    u = intr.fx * c[:, 0] / safe_z + intr.cx
    v = intr.fy * c[:, 1] / safe_z + intr.cy
    ui, vi = np.floor(u + 0.5), np.floor(v + 0.5)
    h_real = np.minimum(intr.fx * radius_m / safe_z, 65536.0)
    h = np.floor(h_real)
    inside = (z > 0) & (ui >= -h) & (ui < W + h) & (vi >= -h) & (vi < H + h)
    ui = np.clip(np.nan_to_num(ui), 0, W - 1).astype(np.int64)
    vi = np.clip(np.nan_to_num(vi), 0, H - 1).astype(np.int64)
    half = h.astype(np.int64) // 2
    d = np.where(depth_m > 0, depth_m, 0.0).astype(np.float64)
    best = d[vi, ui]
    for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        best = np.maximum(best, d[np.clip(vi + dy * half, 0, H - 1), np.clip(ui + dx * half, 0, W - 1)])
    in_front = inside & (best > 0) & (z - radius_m < best)
    ambiguous = _near_rounding(u) | _near_rounding(v) | _near_rounding(h_real - 0.5) | (np.abs(z) < 1e-6)
    ambiguous |= inside & (best > 0) & (np.abs(z - radius_m - best) < AMBIGUOUS_METRES)
    return in_front, ambiguous & (z > -1e-6)


def listed_bricks(marked: MarkedBricks, stored: np.ndarray, depth_m: np.ndarray, intr: Intrinsics,
                  T_world_cam: np.ndarray, origin_m, voxel_size_m: float) -> MarkedBricks:
    """The bricks one integration visits: the marked ones and the stored ones ((N, 3) brick
    coordinates of occupied bricks / allocated blocks, origin_m their grid's corner) that
    `view_front` finds in front of the measured surface (sure / maybe as MarkedBricks)."""
    stored = np.asarray(stored, np.int64).reshape(-1, 3)
    side = BRICK_SIZE * voxel_size_m
    T_cw = inverse(np.asarray(T_world_cam, np.float64))
    centres = (stored + 0.5) * side + np.asarray(origin_m, np.float64)
    front, ambiguous = view_front(centres @ T_cw[:3, :3].T + T_cw[:3, 3], 0.5 * np.sqrt(3.0) * side, depth_m, intr)
    union = lambda *a: np.unique(np.concatenate([np.asarray(x, np.int64).reshape(-1, 3) for x in a]), axis=0)  # noqa: E731
    return MarkedBricks(union(marked.sure, stored[front & ~ambiguous]), union(marked.maybe, stored[front | ambiguous]))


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
    ambiguous = _near_rounding(u) | _near_rounding(v) | (np.abs(z) < 1e-6)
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
    bricks: Optional[MarkedBricks] = None,
) -> IntegrateResult:
    """One projective integration (unquantised) of a dense volume under the module's rule:
    voxels of the listed bricks (`bricks`, default `listed_bricks` of this volume: the marked
    ones and the occupied ones in front of the surface) with sdf = depth(nearest pixel) - z_cam >=
    -truncation_m are averaged with tsdf_obs = min(sdf / truncation_m, 1), except that a
    free-space observation near the band (truncation_m < sdf <= FREE_SPACE_GATE_TRUNCATIONS
    truncations, +1) is left out where the stored TSDF is below FREE_SPACE_MIN_TSDF (see
    shaders/include/tsdf_update.glsl for why). Colour (0..255 floats, weight capped at min(max_weight, 255 / 8))
    is averaged into the voxels with |sdf| <= truncation_m. `updated` in the result marks the
    voxels the rule changed; `ambiguous` those where float32 rounding (pixel choice, band edge,
    brick marking) may decide differently on the GPU."""
    if bricks is None:
        marked = mark_bricks(depth_m, intr, T_world_cam, origin_m, voxel_size_m, truncation_m, tsdf.shape)
        occupied = np.argwhere(brick_occupancy(weight))
        bricks = listed_bricks(marked, occupied, depth_m, intr, T_world_cam, origin_m, voxel_size_m)
    p_c = voxel_centres(tsdf.shape, origin_m, voxel_size_m) @ inverse(T_world_cam)[:3, :3].T
    p_c += inverse(T_world_cam)[:3, 3]
    inside, vi, ui, ambiguous = _project(p_c, intr, depth_m)
    d = depth_m[vi, ui].astype(np.float64)
    sdf = d - p_c[..., 2]
    w_img = cos_depth_weights(depth_m, intr) if weighting == "cos_depth" else np.ones(depth_m.shape)
    w_obs = w_img[vi, ui]
    observed = inside & (d > 0) & (w_obs > 0)
    band = observed & (np.abs(sdf) <= truncation_m)
    sure, maybe = brick_mask(bricks.sure, tsdf.shape), brick_mask(bricks.maybe, tsdf.shape)
    gate_m = FREE_SPACE_GATE_TRUNCATIONS * truncation_m
    gated = observed & (sdf > truncation_m) & (sdf <= gate_m)
    front = (gated & (tsdf >= FREE_SPACE_MIN_TSDF)) | (observed & (sdf > gate_m))
    update = band | (front & sure)
    ambiguous |= inside & (d > 0) & (np.abs(np.abs(sdf) - truncation_m) < AMBIGUOUS_METRES)
    ambiguous |= inside & (d > 0) & (np.abs(sdf - gate_m) < AMBIGUOUS_METRES)
    ambiguous |= front & maybe & ~sure
    ambiguous |= gated & (np.abs(tsdf - FREE_SPACE_MIN_TSDF) < AMBIGUOUS_TSDF)
    w = weight.astype(np.float64)
    t_obs = np.minimum(sdf / truncation_m, 1.0)
    new_t = np.where(update, (w * tsdf + w_obs * t_obs) / np.where(update, w + w_obs, 1.0), tsdf)
    new_w = np.where(update, np.minimum(w + w_obs, max_weight), w)
    out_c = out_cw = None
    if color is not None and color_image is not None:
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
