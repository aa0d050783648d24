"""Exact signed-distance primitives with ray intersection and an albedo texture.

Each primitive has a local frame: p_local = R^T (p_world - center), R the (3, 3) local-to-world
rotation. All lengths are metres. Signed distances are positive in free space (outside a solid
object; inside the room) and are exact Euclidean distances (Inigo Quilez's closed forms).

Ray intersection takes one origin (3,) and directions (N, 3) of any non-zero length and returns the
ray parameter t (N,) float64 of the first entering hit, in units of the direction length
(p = o + t d), np.inf where the ray misses. Analytic for sphere, box, cylinder and room; sphere
tracing plus Newton refinement (|sdf| < 1e-9 m typical) for the rounded box and the torus.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from . import texture

TRACE_TOL_M = 1e-5
TRACE_MAX_ITER = 160
NEWTON_STEPS = 3
CHUNK_RAYS = 16384
_TINY = 1e-300


def _nonzero(d: np.ndarray) -> np.ndarray:
    """`d` with exact zeros replaced by a tiny positive number (slab divisions stay finite or inf)."""
    return np.where(d == 0.0, _TINY, d)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product (...,) of (..., 3) arrays (explicit columns: fast for short rows)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def _max3(a: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(a[..., 0], a[..., 1]), a[..., 2])


def _min3(a: np.ndarray) -> np.ndarray:
    return np.minimum(np.minimum(a[..., 0], a[..., 1]), a[..., 2])


def _quadratic_near(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roots of a t^2 + 2 b t + c = 0 as (near, far), stable form; nan where there are none."""
    disc = b * b - a * c
    ok = disc >= 0.0
    root = np.sqrt(np.where(ok, disc, 0.0))
    q = -(b + np.copysign(root, b))
    q = np.where(q == 0.0, _TINY, q)
    r1, r2 = q / a, c / q
    near = np.where(ok, np.minimum(r1, r2), np.nan)
    far = np.where(ok, np.maximum(r1, r2), np.nan)
    return near, far


def box_sdf(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Exact signed distance (..., ) of points p (..., 3) to the axis-aligned box |x| <= half."""
    q = np.abs(p) - half
    return _norm(np.maximum(q, 0.0)) + np.minimum(_max3(q), 0.0)


def slab(o: np.ndarray, d: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ray parameters (N,) of the axis-aligned box |x| <= half (entry > exit: miss)."""
    inv = 1.0 / _nonzero(d)
    t1 = (-half - o) * inv
    t2 = (half - o) * inv
    return _max3(np.minimum(t1, t2)), _min3(np.maximum(t1, t2))


class Primitive:
    """Base class: a solid with a local frame, exact SDF, albedo and ray intersection.

    name: label used in renders and docs. center_m: (3,) world position of the local origin.
    rotation: (3, 3) local-to-world rotation (identity if None). bound_radius_m: radius of a
    sphere about the local origin that contains the solid's surface (used to cull rays).
    """

    def __init__(self, name: str, center_m, rotation: Optional[np.ndarray], bound_radius_m: float):
        self.name = name
        self.center_m = np.asarray(center_m, dtype=np.float64).reshape(3)
        self.rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        self._rotated = not np.array_equal(self.rotation, np.eye(3))
        self.bound_radius_m = float(bound_radius_m)

    def to_local(self, points_m: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> local points (..., 3)."""
        q = points_m - self.center_m
        if not self._rotated:
            return q
        r = self.rotation
        return q[..., 0:1] * r[0] + q[..., 1:2] * r[1] + q[..., 2:3] * r[2]

    def sdf(self, points_m: np.ndarray) -> np.ndarray:
        """Signed distance (...,) in metres of world points (..., 3); positive outside the solid."""
        return self.local_sdf(self.to_local(points_m))

    def color(self, points_m: np.ndarray) -> np.ndarray:
        """Albedo (..., 3) uint8 RGB of world points (..., 3) on (or near) the surface."""
        return self.local_color(self.to_local(points_m))

    def normal(self, points_m: np.ndarray) -> np.ndarray:
        """Unit SDF gradient (N, 3) at world points (N, 3) on the surface: points into free space."""
        g = self.local_normal(self.to_local(points_m))
        return self.to_world_dir(g / np.maximum(_norm(g), _TINY)[:, None])

    def local_normal(self, p: np.ndarray) -> np.ndarray:
        """Unnormalised SDF gradient (N, 3) at local points; tetrahedral central differences."""
        h = 1e-6
        offsets = np.array([[1, -1, -1], [-1, -1, 1], [-1, 1, -1], [1, 1, 1]], dtype=np.float64)
        return sum(k * self.local_sdf(p + h * k)[:, None] for k in offsets)

    def to_world_dir(self, v: np.ndarray) -> np.ndarray:
        """Local directions (N, 3) -> world directions (N, 3)."""
        return np.einsum("ij,nj->ni", self.rotation, v) if self._rotated else v

    def intersect(self, origin_m: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """First entering hit t (N,) of rays origin_m + t dirs (world), np.inf where missed.

        Rays are culled against the bounding sphere in chunks; the survivors are intersected
        together (one sphere-tracing loop for the whole image).
        """
        t = np.full(len(dirs), np.inf)
        if len(dirs) == 0:
            return t
        oc = origin_m - self.center_m
        c = float(oc @ oc) - self.bound_radius_m**2
        parts = []
        for i in range(0, len(dirs), CHUNK_RAYS):
            d = dirs[i:i + CHUNK_RAYS]
            near, far = _quadratic_near(_dot(d, d), _dot(d, oc), c)
            keep = np.flatnonzero(far > 0.0)
            parts.append((keep + i, np.maximum(near[keep], 0.0), far[keep]))
        cand, t0, t1 = (np.concatenate(x) for x in zip(*parts))
        if cand.size:
            t[cand] = self.local_intersect(self.to_local(origin_m), self.to_local_dir(dirs[cand]), t0, t1)
        return t

    def to_local_dir(self, v: np.ndarray) -> np.ndarray:
        """World directions (N, 3) -> local directions (N, 3)."""
        return np.einsum("ji,nj->ni", self.rotation, v) if self._rotated else v

    def local_intersect(self, o, d, t0, t1) -> np.ndarray:
        """Hits (M,) of local rays o + t d (M, 3) known to be within [t0, t1]; sphere traced."""
        return self.sphere_trace(o, d, t0, t1)

    def sphere_trace(self, o, d, t0, t1) -> np.ndarray:
        """Sphere-trace the local SDF from t0 until |sdf| < TRACE_TOL_M or t > t1, then refine."""
        inv_len = 1.0 / _norm(d)
        out = np.full(len(d), np.inf)
        idx = np.arange(len(d))
        t = np.array(t0, dtype=np.float64)
        for _ in range(TRACE_MAX_ITER):
            f = self.local_sdf(o + t[:, None] * d[idx])
            hit = f < TRACE_TOL_M
            out[idx[hit]] = t[hit]
            t = t + f * inv_len[idx]
            keep = ~hit & (t <= t1[idx])
            idx, t = idx[keep], t[keep]
            if idx.size == 0:
                break
        good = np.flatnonzero(np.isfinite(out))
        out[good] = self.newton(o, d[good], out[good])
        return out

    def newton(self, o, d, t) -> np.ndarray:
        """Safeguarded Newton steps on sdf(o + t d) = 0 (central-difference derivative along the
        ray); a step is kept only where it reduces |sdf|."""
        h = 1e-7
        f = self.local_sdf(o + t[:, None] * d)
        for _ in range(NEWTON_STEPS):
            g = (self.local_sdf(o + (t + h)[:, None] * d) - self.local_sdf(o + (t - h)[:, None] * d)) / (2 * h)
            ok = np.abs(g) > 1e-9
            t_new = t - np.where(ok, f / np.where(ok, g, 1.0), 0.0)
            f_new = self.local_sdf(o + t_new[:, None] * d)
            better = np.abs(f_new) < np.abs(f)
            t, f = np.where(better, t_new, t), np.where(better, f_new, f)
        return t

    def local_sdf(self, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def local_color(self, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class Sphere(Primitive):
    """Sphere of radius_m about center_m; latitude/longitude checker albedo."""

    def __init__(self, center_m, radius_m: float, colors=((200, 40, 40), (240, 230, 220))):
        super().__init__("sphere", center_m, None, radius_m)
        self.radius_m = float(radius_m)
        self.colors = colors

    def local_sdf(self, p):
        return _norm(p) - self.radius_m

    def normal(self, points_m):
        q = points_m - self.center_m
        return q / _norm(q)[:, None]

    def local_intersect(self, o, d, t0, t1):
        c = float(o @ o) - self.radius_m**2
        if c <= 0.0:
            return np.full(len(d), np.inf)
        near, _ = _quadratic_near(_dot(d, d), _dot(d, o), np.full(len(d), c))
        return np.where(near > 0.0, near, np.inf)

    def local_color(self, p):
        lon = np.arctan2(p[..., 1], p[..., 0])
        lat = np.arcsin(np.clip(p[..., 2] / np.maximum(_norm(p), _TINY), -1, 1))
        return texture.checker2(lon / (np.pi / 6), lat / (np.pi / 8), *self.colors)


class Box(Primitive):
    """Box of outer half-extents half_m (3,), edges rounded with radius rounding_m (0 = sharp)."""

    def __init__(self, name, center_m, half_m, rotation=None, rounding_m: float = 0.0,
                 cell_m: float = 0.1, colors=((60, 160, 70), (230, 210, 60))):
        half = np.asarray(half_m, dtype=np.float64)
        super().__init__(name, center_m, rotation, float(np.linalg.norm(half)) + 1e-6)
        self.half_m = half
        self.rounding_m = float(rounding_m)
        self.cell_m = cell_m
        self.colors = colors

    def local_sdf(self, p):
        r = self.rounding_m
        return box_sdf(p, self.half_m - r) - r

    def local_normal(self, p):
        """Exact gradient on the surface: nearest face axis (sharp) or from the inner box (rounded)."""
        if self.rounding_m > 0.0:
            q = np.maximum(np.abs(p) - (self.half_m - self.rounding_m), 0.0)
            return np.copysign(q, p)
        excess = np.abs(p) - self.half_m
        axis = np.argmax(excess, axis=1)
        out = np.zeros_like(p)
        rows = np.arange(len(p))
        out[rows, axis] = np.sign(p[rows, axis])
        return out

    def local_intersect(self, o, d, t0, t1):
        enter, leave = slab(o, d, self.half_m)
        if self.rounding_m == 0.0:
            return np.where((enter <= leave) & (enter > 0.0), enter, np.inf)
        hit = (enter <= leave) & (leave > 0.0)
        start = np.maximum(enter, 0.0)
        out = np.where(hit, start, np.inf)
        # Entry points on a face's flat part (only the face axis beyond the inner box) are exact;
        # the rest (near rounded edges, or an origin inside the outer box) are sphere traced.
        p = o + np.where(hit, start, 0.0)[:, None] * d
        beyond = np.abs(p) > self.half_m - self.rounding_m
        idx = np.flatnonzero(hit & ((beyond.sum(axis=1) > 1) | (enter <= 0.0)))
        out[idx] = self.sphere_trace(o, d[idx], start[idx], leave[idx])
        return out

    def local_color(self, p):
        return texture.checker3(p / self.cell_m, *self.colors)


class Cylinder(Primitive):
    """Solid cylinder about the local z axis: radius radius_m, |z| <= half_height_m."""

    def __init__(self, center_m, radius_m: float, half_height_m: float, rotation=None,
                 colors=((40, 70, 200), (120, 220, 230))):
        super().__init__("cylinder", center_m, rotation, float(np.hypot(radius_m, half_height_m)) + 1e-6)
        self.radius_m = float(radius_m)
        self.half_height_m = float(half_height_m)
        self.colors = colors

    def local_sdf(self, p):
        dx = np.hypot(p[..., 0], p[..., 1]) - self.radius_m
        dz = np.abs(p[..., 2]) - self.half_height_m
        outside = np.hypot(np.maximum(dx, 0.0), np.maximum(dz, 0.0))
        return outside + np.minimum(np.maximum(dx, dz), 0.0)

    def local_normal(self, p):
        """Exact gradient on the surface: cap normal or radial side normal, whichever face is nearer."""
        rho = np.maximum(np.hypot(p[:, 0], p[:, 1]), _TINY)
        cap = np.abs(p[:, 2]) - self.half_height_m > rho - self.radius_m
        side = np.stack([p[:, 0] / rho, p[:, 1] / rho, np.zeros(len(p))], axis=1)
        top = np.stack([np.zeros(len(p)), np.zeros(len(p)), np.sign(p[:, 2])], axis=1)
        return np.where(cap[:, None], top, side)

    def local_intersect(self, o, d, t0, t1):
        r, h = self.radius_m, self.half_height_m
        c = float(o[:2] @ o[:2]) - r * r
        t = np.full(len(d), np.inf)
        if c > 0.0:
            a = d[:, 0] ** 2 + d[:, 1] ** 2
            near, _ = _quadratic_near(a, d[:, 0] * o[0] + d[:, 1] * o[1], np.full(len(d), c))
            z = o[2] + near * d[:, 2]
            t = np.where((near > 0.0) & (np.abs(z) <= h), near, t)
        if abs(o[2]) > h:
            tc = (np.copysign(h, o[2]) - o[2]) / _nonzero(d[:, 2])
            xy = o[:2] + tc[:, None] * d[:, :2]
            on_cap = (tc > 0.0) & (xy[:, 0] ** 2 + xy[:, 1] ** 2 <= r * r)
            t = np.where(on_cap, np.minimum(t, tc), t)
        return t

    def local_color(self, p):
        ang = np.arctan2(p[..., 1], p[..., 0])
        return texture.checker2(ang / (np.pi / 6), p[..., 2] / 0.08, *self.colors)


class Torus(Primitive):
    """Torus in the local xy plane: major radius major_m (ring), minor radius minor_m (tube)."""

    def __init__(self, center_m, major_m: float, minor_m: float, rotation=None,
                 colors=((240, 140, 30), (110, 40, 150))):
        super().__init__("torus", center_m, rotation, major_m + minor_m + 1e-6)
        self.major_m = float(major_m)
        self.minor_m = float(minor_m)
        self.colors = colors

    def local_sdf(self, p):
        ring = np.hypot(p[..., 0], p[..., 1]) - self.major_m
        return np.hypot(ring, p[..., 2]) - self.minor_m

    def local_intersect(self, o, d, t0, t1):
        """Sphere trace within the bounding sphere clipped to the tube's slab |z| <= minor_m."""
        dz = _nonzero(d[:, 2])
        za, zb = (-self.minor_m - o[2]) / dz, (self.minor_m - o[2]) / dz
        t0, t1 = np.maximum(t0, np.minimum(za, zb)), np.minimum(t1, np.maximum(za, zb))
        out = np.full(len(d), np.inf)
        idx = np.flatnonzero(t0 <= t1)
        out[idx] = self.sphere_trace(o, d[idx], t0[idx], t1[idx])
        return out

    def local_normal(self, p):
        """Exact gradient: from the nearest point of the ring (radius major_m) to p."""
        rho = np.maximum(np.hypot(p[:, 0], p[:, 1]), _TINY)
        scale = self.major_m / rho
        return p - np.stack([p[:, 0] * scale, p[:, 1] * scale, np.zeros(len(p))], axis=1)

    def local_color(self, p):
        u = np.arctan2(p[..., 1], p[..., 0])
        v = np.arctan2(p[..., 2], np.hypot(p[..., 0], p[..., 1]) - self.major_m)
        return texture.checker2(u / (np.pi / 8), v / (np.pi / 3), *self.colors)


class Room(Primitive):
    """The solid outside an axis-aligned box room seen from inside: floor, ceiling and four walls.

    The free space is |p_local| < half_m; the SDF is minus the exact box SDF (exact on both sides).
    plain_rgb: one albedo for every face (a low-texture room), or None for texture.ROOM_FACES.
    """

    def __init__(self, center_m, half_m, plain_rgb=None):
        super().__init__("room", center_m, None, np.inf)  # axis-aligned: intersect skips rotation
        self.half_m = np.asarray(half_m, dtype=np.float64)
        self.plain_rgb = None if plain_rgb is None else np.asarray(plain_rgb, dtype=np.uint8).reshape(3)

    def local_sdf(self, p):
        return -box_sdf(p, self.half_m)

    def intersect(self, origin_m, dirs):
        o = self.to_local(origin_m)
        if np.any(np.abs(o) >= self.half_m):
            raise ValueError(f"camera origin {origin_m.tolist()} is outside the room")
        return np.concatenate([slab(o, dirs[i:i + CHUNK_RAYS], self.half_m)[1]
                               for i in range(0, len(dirs), CHUNK_RAYS)])

    def normal(self, points_m):
        """Unit inward (free-space facing) normal (N, 3) of the nearest face."""
        face = self.face(self.to_local(points_m))
        out = np.zeros((len(face), 3))
        out[np.arange(len(face)), face // 2] = np.where(face % 2 == 0, 1.0, -1.0)
        return out

    def face(self, p: np.ndarray) -> np.ndarray:
        """Index (...,) of the nearest face: 0/1 = -x/+x wall, 2/3 = -y/+y wall, 4 floor, 5 ceiling."""
        g = self.half_m - np.abs(p)
        axis = np.where((g[..., 0] <= g[..., 1]) & (g[..., 0] <= g[..., 2]), 0,
                        np.where(g[..., 1] <= g[..., 2], 1, 2))
        side = np.take_along_axis(p, axis[..., None], axis=-1)[..., 0] > 0.0
        return 2 * axis + side

    def local_color(self, p):
        if self.plain_rgb is not None:
            return np.broadcast_to(self.plain_rgb, p.shape[:-1] + (3,)).copy()
        return texture.room_albedo(p + self.half_m, self.face(p))
