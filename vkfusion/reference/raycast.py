"""numpy reference of surface prediction and rendering (shaders/raycast.comp, shaders/render.comp,
shaders/include/tsdf_sample.glsl). Volumes are (X, Y, Z) arrays; rays are evaluated in float64."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..camera import Intrinsics

STEP_FRACTION = 0.8  # of tsdf * truncation, the empty-space step while the TSDF is positive
BRICK_SIZE = 8  # voxels per brick edge (shaders/include/tsdf_voxel.glsl)
BRICK_EXIT_MARGIN = 0.01  # voxels past the exit of an unoccupied brick


class Grid:
    """TSDF values and weights of a volume with its geometry (origin_m = corner of voxel 0)."""

    def __init__(self, tsdf, weight, origin_m, voxel_size_m, truncation_m):
        self.tsdf = np.asarray(tsdf, np.float64)
        self.weight = np.asarray(weight)
        self.origin_m = np.asarray(origin_m, np.float64)
        self.voxel_size_m = float(voxel_size_m)
        self.truncation_m = float(truncation_m)
        self.res = np.array(self.tsdf.shape)
        B = -(-self.res // BRICK_SIZE)
        padded = np.zeros(B * BRICK_SIZE, bool)
        padded[:self.res[0], :self.res[1], :self.res[2]] = self.weight > 0
        # (BX, BY, BZ) occupancy: bricks of 8^3 voxels holding a voxel of weight > 0
        self.bricks = padded.reshape(B[0], BRICK_SIZE, B[1], BRICK_SIZE, B[2], BRICK_SIZE).any(axis=(1, 3, 5))


def _lerp_known(f0, ok0, f1, ok1, t):
    """Linear interpolation where both ends are known, the known end where one is."""
    return np.where(ok0 & ok1, f0 + (f1 - f0) * t, np.where(ok0, f0, f1)), ok0 | ok1


def trilinear_observed(values: np.ndarray, observed: np.ndarray, a: np.ndarray):
    """Axis-by-axis trilinear interpolation over the observed corners (tsdf_sample.glsl):
    values, observed (N, 2, 2, 2) indexed [n, dx, dy, dz]; a (N, 3) fractional position ->
    (f (N,), ok (N,)); each lerp (x, then y, then z) falls back to its one known end."""
    e, e_ok = _lerp_known(values[:, 0], observed[:, 0], values[:, 1], observed[:, 1], a[:, 0, None, None])
    f, f_ok = _lerp_known(e[:, 0], e_ok[:, 0], e[:, 1], e_ok[:, 1], a[:, 1, None])
    g, g_ok = _lerp_known(f[:, 0], f_ok[:, 0], f[:, 1], f_ok[:, 1], a[:, 2])
    return np.where(g_ok, g, 0.0), g_ok


def sample_tsdf(g: Grid, p_w: np.ndarray):
    """Trilinear TSDF at (N, 3) world points over the observed (weight > 0) corners
    (`trilinear_observed`) -> (f (N,), ok (N,)); ok is False where a corner is outside the grid or
    none is observed."""
    c = (p_w - g.origin_m) / g.voxel_size_m - 0.5
    c0 = np.floor(c)
    inside = np.all(c0 >= 0, axis=1) & np.all(c0 + 1 <= g.res - 1, axis=1)
    i = np.where(inside[:, None], c0, 0).astype(np.int64)
    values = np.zeros((len(p_w), 2, 2, 2))
    observed = np.zeros((len(p_w), 2, 2, 2), bool)
    for dx, dy, dz in np.ndindex(2, 2, 2):
        idx = (i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz)
        values[:, dx, dy, dz] = g.tsdf[idx]
        observed[:, dx, dy, dz] = g.weight[idx] > 0
    f, ok = trilinear_observed(values, observed, c - c0)
    ok &= inside
    return np.where(ok, f, 0.0), ok


def tsdf_gradient(g: Grid, p_w: np.ndarray):
    """Central-difference gradient (step one voxel) -> (grad (N, 3), ok (N,))."""
    grad = np.zeros_like(p_w)
    ok = np.ones(len(p_w), bool)
    for a in range(3):
        h = np.zeros(3)
        h[a] = g.voxel_size_m
        fp, okp = sample_tsdf(g, p_w + h)
        fm, okm = sample_tsdf(g, p_w - h)
        grad[:, a] = fp - fm
        ok &= okp & okm
    return grad, ok


def _box_interval(g: Grid, c: np.ndarray, d: np.ndarray, min_depth_m: float, max_depth_m: float):
    lo = g.origin_m + 0.5 * g.voxel_size_m
    hi = g.origin_m + (g.res - 0.5) * g.voxel_size_m
    z0 = np.full(len(d), float(min_depth_m))
    z1 = np.full(len(d), float(max_depth_m))
    for a in range(3):
        zero = d[:, a] == 0
        outside = zero & ((c[a] < lo[a]) | (c[a] > hi[a]))
        safe = np.where(zero, 1.0, d[:, a])
        t0, t1 = (lo[a] - c[a]) / safe, (hi[a] - c[a]) / safe
        z0 = np.where(zero, z0, np.maximum(z0, np.minimum(t0, t1)))
        z1 = np.where(zero, z1, np.minimum(z1, np.maximum(t0, t1)))
        z1 = np.where(outside, -np.inf, z1)
    return z0, z1


def _skip_empty_bricks(g: Grid, c: np.ndarray, d: np.ndarray, z: np.ndarray):
    """-> (z', skipped): where the brick holding the lowest trilinear corner of c + z d is
    unoccupied, z' = 0.01 voxel past the exit of that brick's (half-voxel shifted) box."""
    o = (c - g.origin_m) / g.voxel_size_m - 0.5
    dv = d / g.voxel_size_m
    corner = np.clip(np.floor(o + z[:, None] * dv), 0, g.res - 1).astype(np.int64)
    b = corner // BRICK_SIZE
    empty = ~g.bricks[b[:, 0], b[:, 1], b[:, 2]]
    lo = (b * BRICK_SIZE).astype(np.float64)
    bound = np.where(dv > 0, lo + BRICK_SIZE, lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dv != 0, (bound - o) / np.where(dv != 0, dv, 1.0), np.inf)
    z_exit = np.maximum(t.min(axis=1), z) + BRICK_EXIT_MARGIN / np.linalg.norm(dv, axis=1)
    return np.where(empty, z_exit, z), empty


def _march(g: Grid, c: np.ndarray, d: np.ndarray, min_depth_m: float, max_depth_m: float,
           window: Optional[tuple[np.ndarray, np.ndarray]] = None) -> np.ndarray:
    """Camera z of the first + to - crossing of each ray c + z d (0 = none), then one secant step.
    Rays jump over unoccupied bricks (no sample there can be defined) and stay within the per-ray
    camera-z window (lo, hi) when given."""
    n = len(d)
    z, z_end = _box_interval(g, c, d, min_depth_m, max_depth_m)
    if window is not None:
        z, z_end = np.maximum(z, window[0]), np.minimum(z_end, window[1])
    z_step = g.voxel_size_m / np.linalg.norm(d, axis=1)
    z_prev, f_prev, f_hit_side = np.zeros(n), np.zeros(n), np.zeros(n)
    prev_ok = np.zeros(n, bool)
    active = z <= z_end
    hit = np.zeros(n, bool)
    while active.any():
        idx = np.nonzero(active)[0]
        z_skip, skipped = _skip_empty_bricks(g, c, d[idx], z[idx])
        if skipped.any():
            s = idx[skipped]
            z[s] = z_skip[skipped]
            prev_ok[s] = False
            active[s] = z[s] <= z_end[s]
            idx = idx[~skipped]
        f, ok = sample_tsdf(g, c + z[idx, None] * d[idx])
        crossing = ok & prev_ok[idx] & (f_prev[idx] > 0) & (f <= 0)
        back = ok & prev_ok[idx] & (f_prev[idx] < 0) & (f > 0)
        hit[idx[crossing]] = True
        f_hit_side[idx[crossing]] = f[crossing]
        active[idx[crossing | back]] = False
        go = idx[~(crossing | back)]
        keep = ~(crossing | back)
        step = np.where(ok & (f > 0), np.maximum(z_step[idx], STEP_FRACTION * f * g.truncation_m * z_step[idx] / g.voxel_size_m), z_step[idx])
        prev_ok[go], f_prev[go], z_prev[go] = ok[keep], f[keep], z[go]
        z[go] += step[keep]
        active[go] = z[go] <= z_end[go]
    return _refine(g, c, d, np.where(hit, z, 0.0), z_prev, f_prev, f_hit_side, hit)


def _refine(g, c, d, z, z_prev, f_prev, f, hit):
    out = np.zeros(len(d))
    h = np.nonzero(hit)[0]
    z_hit = z_prev[h] + (z[h] - z_prev[h]) * f_prev[h] / (f_prev[h] - f[h])
    f_hit, ok = sample_tsdf(g, c + z_hit[:, None] * d[h])
    ahead = ok & (f_hit > 0)
    behind = ok & (f_hit < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        za = z_hit + (z[h] - z_hit) * f_hit / (f_hit - f[h])
        zb = z_prev[h] + (z_hit - z_prev[h]) * f_prev[h] / (f_prev[h] - f_hit)
    out[h] = np.where(ahead, za, np.where(behind, zb, z_hit))
    return out


def nearest_hint(hint_depth_m: np.ndarray) -> np.ndarray:
    """(H, W): each pixel's own hint depth where valid (> 0), else the smallest valid depth in its
    3x3 neighbourhood, 0 where none."""
    h = np.where(hint_depth_m > 0, hint_depth_m, np.inf).astype(np.float64)
    padded = np.pad(h, 1, constant_values=np.inf)
    H, W = h.shape
    best = np.min([padded[1 + dy:1 + dy + H, 1 + dx:1 + dx + W] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
    best = np.where(np.isfinite(h), h, best)
    return np.where(np.isfinite(best), best, 0.0)


def raycast(g: Grid, intr: Intrinsics, T_world_cam: np.ndarray, min_depth_m: float = 0.0,
            max_depth_m: float = np.inf, hint_depth_m: Optional[np.ndarray] = None, hint_window_m: float = 0.1):
    """-> vertex (H, W, 3) world, normal (H, W, 3) world (NaN where no surface), depth (H, W)
    camera z in metres (0 where no surface). Hits limited to z in [min_depth_m, max_depth_m].
    hint_depth_m (H, W): each ray searches only within hint_window_m of its own hint, or where that
    is invalid of the smallest valid hint in its 3x3 neighbourhood (`nearest_hint`), and has no
    surface where that neighbourhood has none."""
    v, u = np.mgrid[0:intr.height, 0:intr.width].astype(np.float64)
    rays_c = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], -1).reshape(-1, 3)
    T = np.asarray(T_world_cam, np.float64)
    c, d = T[:3, 3], rays_c @ T[:3, :3].T
    if hint_depth_m is None:
        z = _march(g, c, d, min_depth_m, max_depth_m)
    else:
        hint = nearest_hint(np.asarray(hint_depth_m, np.float32)).reshape(-1).astype(np.float32)
        has = hint > 0
        w = np.float32(hint_window_m)
        z = np.zeros(len(d))
        z[has] = _march(g, c, d[has], min_depth_m, max_depth_m, (hint[has] - w, hint[has] + w))
    p = c + z[:, None] * d
    grad, ok = tsdf_gradient(g, p)
    length = np.linalg.norm(grad, axis=1)
    valid = (z > 0) & ok & (length > 0)
    vertex = np.where(valid[:, None], p, np.nan)
    normal = np.where(valid[:, None], grad / np.where(valid, length, 1.0)[:, None], np.nan)
    shape = (intr.height, intr.width)
    return (vertex.reshape(*shape, 3).astype(np.float32), normal.reshape(*shape, 3).astype(np.float32),
            np.where(valid, z, 0.0).reshape(shape).astype(np.float32))


def look_at_pinhole(eye_m, target_m, up, fov_y_deg: float, width: int, height: int):
    """Vision pinhole (Intrinsics, T_world_cam) with the rays of a look-at graphics camera
    (vertical field of view fov_y_deg, image row 0 = top)."""
    eye = np.asarray(eye_m, np.float64)
    f = np.asarray(target_m, np.float64) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, np.float64))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    focal = 0.5 * height / np.tan(np.radians(fov_y_deg) / 2)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = r, -u, f, eye
    return Intrinsics(width, height, focal, focal, width / 2 - 0.5, height / 2 - 0.5), T


def window_depth(eye_depth_m: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """OpenGL window depth in [0, 1] of eye depths (standard perspective, glDepthRange(0, 1));
    1 where eye_depth_m is 0 (no surface)."""
    z = np.asarray(eye_depth_m, np.float64)
    safe = np.where(z > 0, z, 1.0)
    return np.where(z > 0, far_m * (safe - near_m) / ((far_m - near_m) * safe), 1.0).astype(np.float32)


def shade(vertex: np.ndarray, normal: np.ndarray, mode: str, eye_m, light_dir: Optional[np.ndarray] = None,
          voxel_color: Optional[np.ndarray] = None) -> np.ndarray:
    """(H, W, 3) uint8 image of raycast maps: 'shaded' greyscale 0.2 + 0.8 max(0, n.l) (l towards
    the light, the eye when light_dir is None), 'normals' (n + 1) / 2, or 'color' (voxel_color,
    (H, W, 3) floats in [0, 1]); black where vertex is NaN."""
    valid = np.isfinite(vertex[..., 0])
    if mode == "normals":
        rgb = 0.5 * (normal + 1.0)
    elif mode == "color":
        rgb = voxel_color
    else:
        if light_dir is None:
            l = np.asarray(eye_m, np.float64) - vertex
            l /= np.linalg.norm(l, axis=-1, keepdims=True)
        else:
            l = np.broadcast_to(np.asarray(light_dir, np.float64), vertex.shape)
        grey = 0.2 + 0.8 * np.maximum(0.0, np.sum(normal * l, axis=-1))
        rgb = np.repeat(grey[..., None], 3, axis=-1)
    img = np.round(np.clip(np.nan_to_num(rgb), 0.0, 1.0) * 255.0).astype(np.uint8)
    img[~valid] = 0
    return img
