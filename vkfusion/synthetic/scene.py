"""The analytic test room: a closed box room with objects of varied curvature.

Scene (world) axes: x along the room's 4 m length, y along its 3 m width, z up; the origin lies on
the floor at the room's centre, so the floor is the plane z = 0 (`floor_height_m`), the ceiling
z = 2.6 and the walls x = +-2, y = +-1.5. All lengths are metres.

The SDF is the minimum of exact primitive SDFs, positive in free space. In free space it is the
exact Euclidean distance to the surface. Inside solids it is a lower bound on the distance, exact
unless the nearest point of that solid's own surface lies inside another solid (near the contact
lines: objects sink 1 cm into the floor so no thin gaps form, the ledge sinks 5 cm into its wall).
"""
from __future__ import annotations

from functools import lru_cache
from typing import Optional, Sequence

import numpy as np
import trimesh

from ..se3 import exp_so3
from . import surface
from .primitives import Box, Cylinder, Primitive, Room, Sphere, Torus

ROOM_SIZE_M = (4.0, 3.0, 2.6)


def default_objects() -> list[Primitive]:
    """The standard furniture: sphere, rounded box, cylinder, tilted torus and a ledge by a wall."""
    yaw = exp_so3([0.0, 0.0, np.deg2rad(25.0)])
    tilt = exp_so3([np.deg2rad(30.0), 0.0, 0.0])
    return [
        Sphere([-0.45, 0.25, 0.27], 0.28),
        Box("rounded_box", [0.45, 0.30, 0.29], [0.22, 0.18, 0.30], yaw, rounding_m=0.04),
        Cylinder([0.10, -0.45, 0.39], 0.12, 0.40),
        Torus([-0.55, -0.40, 0.15], 0.20, 0.06, tilt),
        Box("ledge", [-0.60, 1.35, 0.20], [0.60, 0.20, 0.20], cell_m=0.2,
            colors=((150, 150, 160), (90, 90, 100))),
    ]


class RoomScene:
    """A room of size room_size_m = (x, y, z) metres, floor at z = 0, centred on x = y = 0.

    objects: solids inside the room (default `default_objects()`). `primitives[0]` is the room
    shell; labels returned by `label` and the renderer index `primitives`. plain_rgb: one albedo for
    the shell's faces (see primitives.Room), None for their checker textures.
    """

    floor_height_m = 0.0
    up_axis = 2

    def __init__(self, objects: Optional[Sequence[Primitive]] = None,
                 room_size_m: Sequence[float] = ROOM_SIZE_M, plain_rgb=None):
        size = np.asarray(room_size_m, dtype=np.float64)
        self.room_min_m = np.array([-size[0] / 2, -size[1] / 2, 0.0])
        self.room_max_m = self.room_min_m + size
        room = Room((self.room_min_m + self.room_max_m) / 2, size / 2, plain_rgb)
        self.primitives: list[Primitive] = [room, *(default_objects() if objects is None else objects)]
        self._meshes: dict[float, trimesh.Trimesh] = {}

    @property
    def names(self) -> list[str]:
        """Primitive names, indexed by label."""
        return [p.name for p in self.primitives]

    @property
    def bounds_m(self) -> np.ndarray:
        """(2, 3) float64: room min and max corners."""
        return np.stack([self.room_min_m, self.room_max_m])

    @property
    def floor_plane(self) -> tuple[np.ndarray, float]:
        """Floor as (unit normal n (3,), offset d): points x on it satisfy n . x + d = 0, n points up."""
        return np.array([0.0, 0.0, 1.0]), -self.floor_height_m

    def sdf_all(self, points_m: np.ndarray) -> np.ndarray:
        """(..., P) signed distance of points (..., 3) to every primitive."""
        p = np.asarray(points_m, dtype=np.float64)
        return np.stack([prim.sdf(p) for prim in self.primitives], axis=-1)

    def sdf(self, points_m: np.ndarray) -> np.ndarray:
        """(...,) float64 signed distance in metres of points (..., 3); positive in free space."""
        p = _points(points_m)
        shape = p.shape[:-1]
        p = p.reshape(-1, 3)
        out = self.primitives[0].sdf(p)
        for prim in self.primitives[1:]:
            q = p - prim.center_m
            lower = np.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2 + q[:, 2] ** 2) - prim.bound_radius_m
            sel = np.flatnonzero(lower < out)
            out[sel] = np.minimum(out[sel], prim.sdf(p[sel]))
        return out.reshape(shape)

    def label(self, points_m: np.ndarray) -> np.ndarray:
        """(...,) int index into `primitives` of the solid whose SDF is smallest at each point."""
        return np.argmin(self.sdf_all(_points(points_m)), axis=-1)

    def color(self, points_m: np.ndarray) -> np.ndarray:
        """(..., 3) uint8 albedo of points (..., 3), taken from the nearest primitive's texture."""
        p = _points(points_m)
        lab = self.label(p)
        out = np.zeros(p.shape[:-1] + (3,), dtype=np.uint8)
        for k, prim in enumerate(self.primitives):
            sel = lab == k
            if np.any(sel):
                out[sel] = prim.color(p[sel])
        return out

    def distance_to_surface(self, points_m: np.ndarray) -> np.ndarray:
        """(...,) unsigned distance in metres to the true surface, |sdf|.

        Exact for points in free space; inside solids a lower bound, exact away from the contact
        lines where solids overlap (see the module docstring).
        """
        return np.abs(self.sdf(points_m))

    def true_mesh(self, spacing_m: float = 0.01) -> trimesh.Trimesh:
        """Marching-cubes mesh of the zero level set on a grid of `spacing_m` (cached per spacing).

        Closed (watertight), face normals pointing into free space, vertices in metres. Vertices
        lie within 1e-3 spacing of the surface except along creases where solids meet (up to
        0.4 spacing there). About 0.5 s at 2 cm and 3-5 s at 1 cm on one core.
        """
        key = float(spacing_m)
        if key not in self._meshes:
            self._meshes[key] = surface.sparse_marching_cubes(
                self.sdf, self.room_min_m, self.room_max_m, key)
        return self._meshes[key].copy()

    def intersect(self, origin_m: np.ndarray, dirs: np.ndarray,
                  subsets: Optional[Sequence[Optional[np.ndarray]]] = None) -> tuple[np.ndarray, np.ndarray]:
        """First hit of rays origin_m (3,) + t dirs (N, 3): (t (N,) float64, label (N,) int16).

        subsets: optional per-primitive index arrays of the only rays that can hit it (None = all),
        e.g. from screen-space bounds. The origin must be in free space (not checked here).
        Every ray from inside the room hits (the room is closed), so t is finite everywhere.
        """
        origin = np.asarray(origin_m, dtype=np.float64).reshape(3)
        subsets = subsets or [None] * len(self.primitives)
        best = np.full(len(dirs), np.inf)
        label = np.zeros(len(dirs), dtype=np.int16)
        for k, (prim, idx) in enumerate(zip(self.primitives, subsets)):
            if idx is None:
                idx = np.arange(len(dirs))
            if len(idx) == 0:
                continue
            t = prim.intersect(origin, dirs[idx])
            closer = t < best[idx]
            best[idx[closer]] = t[closer]
            label[idx[closer]] = k
        return best, label


CORRIDOR_SIZE_M = (14.0, 2.0, 2.6)
PLAIN_RGB = ((200, 200, 195), (190, 190, 186))  # off-white paint: a low-texture corridor


def corridor_objects(length_m: float = CORRIDOR_SIZE_M[0], width_m: float = CORRIDOR_SIZE_M[1]) -> list[Primitive]:
    """What a plain corridor has beside its walls: door frames (10 cm pilasters standing 6 cm
    out of the wall, every 1.6 m, alternating sides), two radiators and a bench, all off-white."""
    half_y = width_m / 2
    plain = dict(colors=PLAIN_RGB, cell_m=1.0)
    out: list[Primitive] = []
    for k, x in enumerate(np.arange(-length_m / 2 + 0.8, length_m / 2 - 0.5, 1.6)):
        side = 1.0 if k % 2 == 0 else -1.0
        out.append(Box("door_frame", [x, side * (half_y - 0.02), 1.05], [0.05, 0.04, 1.05], **plain))
    out.append(Box("radiator", [-1.2, -(half_y - 0.06), 0.45], [0.45, 0.07, 0.30], **plain))
    out.append(Box("radiator", [2.8, half_y - 0.06, 0.45], [0.45, 0.07, 0.30], **plain))
    out.append(Box("bench", [0.6, -(half_y - 0.21), 0.22], [0.70, 0.20, 0.23], rounding_m=0.02, **plain))
    return out


def corridor_scene() -> RoomScene:
    """A low-texture corridor along x: 14 x 2 x 2.6 m, off-white walls, floor and ceiling, with
    door frames, radiators and a bench (`corridor_objects`) as its only relief."""
    return RoomScene(objects=corridor_objects(), room_size_m=CORRIDOR_SIZE_M, plain_rgb=PLAIN_RGB[0])


FAST_MOTION_ROOM_M = (5.0, 5.0, 3.0)  # the room of the fast-motion sequences (sequence.fast_motion_sequence)


def wall_objects(room_size_m: Sequence[float] = FAST_MOTION_ROOM_M) -> list[Primitive]:
    """Furniture standing against the walls of a room centred on x = y = 0: a cabinet, a bookcase,
    a radiator and a low sideboard, one per wall, so a camera close to any wall sees some relief."""
    hx, hy = room_size_m[0] / 2, room_size_m[1] / 2
    return [
        Box("cabinet", [hx - 0.24, 0.6, 0.55], [0.25, 0.45, 0.55], colors=((120, 80, 50), (150, 105, 70))),
        Box("bookcase", [-0.4, hy - 0.16, 0.90], [0.50, 0.17, 0.90], colors=((90, 60, 40), (200, 180, 140))),
        Box("radiator", [-hx + 0.06, -0.5, 0.45], [0.07, 0.55, 0.30], colors=((235, 235, 235), (210, 210, 210))),
        Box("sideboard", [0.7, -hy + 0.21, 0.40], [0.70, 0.22, 0.40], rounding_m=0.03),
    ]


def wall_room_scene() -> RoomScene:
    """The fast-motion room (5 x 5 x 3 m) with the default objects in the middle and
    `wall_objects` against the walls."""
    return RoomScene(objects=default_objects() + wall_objects(), room_size_m=FAST_MOTION_ROOM_M)


def _points(points_m) -> np.ndarray:
    p = np.asarray(points_m, dtype=np.float64)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {p.shape}")
    return p


@lru_cache(maxsize=1)
def default_scene() -> RoomScene:
    """A shared default RoomScene (treat as read-only)."""
    return RoomScene()
