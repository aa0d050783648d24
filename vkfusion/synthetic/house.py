"""The house: building-size analytic scenes (issue #22), rooms joined by doorways, in two layouts.

Scene axes as in `scene`: z up, floor z = 0, ceiling z = 3; the origin lies on the floor at the
centre of the footprint. Interior walls are 12 cm thick Box solids from floor to ceiling with
doorway gaps (0.95 m wide, 2.1 m high, a lintel Box above); furniture (boxes, cylinders, spheres)
stands along the walls of every room, sunk 1 cm into the floor and 2 cm into its wall so that no
thin gaps form. The SDF is RoomScene's (exact in free space), so `true_mesh` and `render` work as
for the room. All lengths are metres. A HouseLayout holds one plan and its walk; LAYOUTS names them.

"ring" (the default), 16 x 10 m (outer walls x = +-8, y = +-5), free floor between inner wall faces:
    living  (SW) x -8.00..-1.56, y -5.00..0.44   6.44 x 5.44 m
    bedroom (NW) x -8.00..-1.56, y  0.56..5.00   6.44 x 4.44 m
    study   (NE) x -1.44..8.00, y -0.94..5.00   9.44 x 5.94 m
    kitchen (SE) x -1.44..8.00, y -5.00..-1.06  9.44 x 3.94 m
Doorways (centre x, y): living-bedroom (-4.5, 0.5), bedroom-study (-1.5, 2.5),
study-kitchen (4.5, -1.0), kitchen-living (-1.5, -3.0): the rooms form a ring.

"hall", 16 x 9 m (x = +-8, y = +-4.5): three rooms side by side north of a 16 m hall.
    dining  (NW) x -8.00..-2.56, y -1.44..4.50   5.44 x 5.94 m
    lounge  (N)  x -2.44..2.44, y -1.44..4.50   4.88 x 5.94 m
    office  (NE) x  2.56..8.00, y -1.44..4.50   5.44 x 5.94 m
    hall    (S)  x -8.00..8.00, y -4.50..-1.56  16.00 x 2.94 m
Doorways: hall-dining (-5.5, -1.5), dining-lounge (-2.5, 1.5), lounge-office (2.5, 1.5),
office-hall (5.5, -1.5). The walk goes dining -> lounge -> office and back along the hall, whose
far end lies beyond the 5 m depth limit for most of the 9 m walked along it.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .noise import NoiseModel
from .primitives import Box, Cylinder, Primitive, Sphere
from .scene import RoomScene
from .sequence import FAST_MOTION_NOISE, SyntheticSequence
from .trajectory import _look_dir, hand_shake, look_at

HOUSE_SIZE_M = (16.0, 10.0, 3.0)
DEFAULT_LAYOUT = "ring"  # the layout every function below takes when given none (a key of LAYOUTS)
WALL_HALF_M = 0.06
DOOR_WIDTH_M = 0.95
DOOR_HEIGHT_M = 2.1
_SINK_M = 0.02  # how far furniture and walls reach into the solid they stand against


@dataclass(frozen=True)
class HouseRoom:
    """A room's free floor rectangle [min_xy_m, max_xy_m] (2,) metres, between inner wall faces."""

    name: str
    min_xy_m: tuple[float, float]
    max_xy_m: tuple[float, float]

    @property
    def centre_xy_m(self) -> np.ndarray:
        return (np.asarray(self.min_xy_m) + np.asarray(self.max_xy_m)) / 2

    def contains(self, points_m: np.ndarray) -> np.ndarray:
        """(...,) bool: the points' (..., >= 2) x, y lie in the floor rectangle."""
        p = np.asarray(points_m, dtype=np.float64)[..., :2]
        return np.all((p >= self.min_xy_m) & (p <= self.max_xy_m), axis=-1)


@dataclass(frozen=True)
class Doorway:
    """A gap of width_m x height_m in the interior wall whose normal is axis `normal_axis` (0 = x:
    the wall is the plane x = centre_xy_m[0]) joining rooms[0] and rooms[1]."""

    rooms: tuple[str, str]
    centre_xy_m: tuple[float, float]
    normal_axis: int
    width_m: float = DOOR_WIDTH_M
    height_m: float = DOOR_HEIGHT_M


ROOMS = (
    HouseRoom("living", (-8.0, -5.0), (-1.5 - WALL_HALF_M, 0.5 - WALL_HALF_M)),
    HouseRoom("bedroom", (-8.0, 0.5 + WALL_HALF_M), (-1.5 - WALL_HALF_M, 5.0)),
    HouseRoom("study", (-1.5 + WALL_HALF_M, -1.0 + WALL_HALF_M), (8.0, 5.0)),
    HouseRoom("kitchen", (-1.5 + WALL_HALF_M, -5.0), (8.0, -1.0 - WALL_HALF_M)),
)
DOORWAYS = (
    Doorway(("living", "bedroom"), (-4.5, 0.5), 1),
    Doorway(("bedroom", "study"), (-1.5, 2.5), 0),
    Doorway(("study", "kitchen"), (4.5, -1.0), 1),
    Doorway(("kitchen", "living"), (-1.5, -3.0), 0),
)
# Interior walls: (normal axis, position of the plane, span along the wall (lo, hi), colours).
WALLS = (
    (0, -1.5, (-5.0, 5.0), ((214, 200, 178), (184, 166, 140))),
    (1, 0.5, (-8.0, -1.5), ((196, 214, 200), (156, 184, 164))),
    (1, -1.0, (-1.5, 8.0), ((210, 196, 220), (172, 156, 190))),
)


def _box(name, lo, hi, colors, cell_m=0.1, rounding_m=0.0) -> Box:
    """Box spanning corners lo..hi (3,) metres."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return Box(name, (lo + hi) / 2, (hi - lo) / 2, rounding_m=rounding_m, cell_m=cell_m, colors=colors)


def wall_solids(layout: "HouseLayout") -> list[Primitive]:
    """A layout's interior walls as Box pieces between doorways, and a lintel Box above each
    doorway; they reach 5 cm into the outer walls, floor and ceiling."""
    out: list[Primitive] = []
    top = layout.size_m[2] + 0.05
    for axis, at, (lo, hi), colors in layout.walls:
        gaps = sorted(d.centre_xy_m[1 - axis] for d in layout.doorways
                      if d.normal_axis == axis and d.centre_xy_m[axis] == at)
        edges = [lo - 0.05] + [e for g in gaps for e in (g - DOOR_WIDTH_M / 2, g + DOOR_WIDTH_M / 2)] + [hi + 0.05]
        for a, b in zip(edges[0::2], edges[1::2]):
            out.append(_wall_box("wall", axis, at, a, b, -0.05, top, colors))
        for g in gaps:
            out.append(_wall_box("lintel", axis, at, g - DOOR_WIDTH_M / 2 - 0.01, g + DOOR_WIDTH_M / 2 + 0.01,
                                 DOOR_HEIGHT_M, top, colors))
    return out


def _wall_box(name, axis, at, a, b, z0, z1, colors) -> Box:
    lo, hi = np.array([0.0, 0.0, z0]), np.array([0.0, 0.0, z1])
    lo[axis], hi[axis] = at - WALL_HALF_M, at + WALL_HALF_M
    lo[1 - axis], hi[1 - axis] = a, b
    return _box(name, lo, hi, colors, cell_m=0.5)


WOOD = ((120, 80, 50), (160, 115, 75))
DARK_WOOD = ((80, 55, 35), (120, 85, 55))
FABRIC_BLUE = ((60, 90, 160), (110, 140, 200))
FABRIC_RED = ((160, 50, 50), (210, 120, 100))
WHITE = ((235, 235, 230), (205, 205, 200))
GREY = ((110, 110, 120), (160, 160, 170))
GREEN = ((50, 130, 60), (120, 190, 90))
YELLOW = ((230, 200, 60), (200, 150, 40))


def ring_furniture() -> list[Primitive]:
    """What stands along the walls of each room of the ring (living, bedroom, study, kitchen, in
    that order). Every piece keeps at least 0.8 m from the walk's centre line (`house_walk`)."""
    s = _SINK_M
    z0 = -0.01
    return [
        # living (x -8..-1.56, y -5..0.44)
        _box("sofa", (-6.2, -5.0 - s, z0), (-3.9, -4.1, 0.45), FABRIC_BLUE, cell_m=0.15, rounding_m=0.04),
        _box("bookcase", (-8.0 - s, -3.0, z0), (-7.62, -1.2, 1.9), DARK_WOOD, cell_m=0.2),
        _box("sideboard", (-7.5, -0.05, z0), (-5.7, 0.44 + s, 0.8), WOOD, cell_m=0.15),
        Sphere((-6.3, 0.2, 0.8 + 0.15 - 0.01), 0.15, colors=((40, 90, 200), (90, 200, 90))),
        Cylinder((-7.45, -4.45, 0.29), 0.25, 0.30, colors=((170, 90, 60), (120, 60, 40))),
        Sphere((-7.45, -4.45, 0.88), 0.32, colors=GREEN),
        _box("armchair", (-2.8, -5.0 - s, z0), (-1.95, -4.15, 0.75), FABRIC_RED, cell_m=0.12, rounding_m=0.06),
        _box("cabinet", (-2.1, -1.9, z0), (-1.56 + s, 0.1, 1.0), WHITE, cell_m=0.25),
        Cylinder((-7.55, -0.6, 0.74), 0.025, 0.75, colors=GREY),
        Sphere((-7.55, -0.6, 1.62), 0.18, colors=YELLOW),
        # bedroom (x -8..-1.56, y 0.56..5)
        _box("bed", (-8.0 - s, 2.4, z0), (-6.0, 4.0, 0.55), ((220, 220, 240), (150, 150, 200)), cell_m=0.2),
        _box("headboard", (-8.0 - s, 2.3, z0), (-7.88, 4.1, 1.05), DARK_WOOD, cell_m=0.2),
        _box("pillow", (-7.85, 2.7, 0.5), (-7.45, 3.7, 0.68), WHITE, cell_m=0.1, rounding_m=0.05),
        _box("bedside_table", (-8.0 - s, 4.2, z0), (-7.5, 4.7, 0.6), WOOD, cell_m=0.1),
        Sphere((-7.73, 4.45, 0.6 + 0.12 - 0.01), 0.12, colors=YELLOW),
        _box("wardrobe", (-4.4, 4.36, z0), (-2.6, 5.0 + s, 2.0), WOOD, cell_m=0.3),
        _box("desk", (-3.4, 0.56 - s, z0), (-2.0, 1.25, 0.76), DARK_WOOD, cell_m=0.15),
        Cylinder((-2.7, 1.55, 0.24), 0.2, 0.25, colors=FABRIC_RED),
        Cylinder((-7.55, 1.0, 0.29), 0.22, 0.30, colors=((200, 190, 150), (150, 130, 90))),
        _box("bookshelf", (-1.94, 3.5, z0), (-1.56 + s, 4.8, 1.8), ((90, 60, 40), (200, 180, 140)), cell_m=0.2),
        # study (x -1.44..8, y -0.94..5)
        _box("bookcase", (0.5, 4.56, z0), (3.5, 5.0 + s, 2.0), ((90, 60, 40), (200, 180, 140)), cell_m=0.25),
        _box("desk", (7.1, 1.7, z0), (8.0 + s, 3.3, 0.76), WOOD, cell_m=0.15),
        _box("monitor", (7.75, 2.2, 0.75), (7.85, 2.8, 1.15), GREY, cell_m=0.1),
        Cylinder((7.4, 4.4, 0.39), 0.08, 0.40, colors=DARK_WOOD),
        Sphere((7.4, 4.4, 0.99), 0.22, colors=((40, 90, 200), (90, 200, 90))),
        _box("piano", (0.0, -0.94 - s, z0), (2.0, -0.3, 1.05), ((30, 30, 35), (90, 90, 100)), cell_m=0.2),
        _box("armchair", (-1.44 - s, 0.15, z0), (-0.55, 1.05, 0.8), FABRIC_BLUE, cell_m=0.12, rounding_m=0.06),
        _box("filing_cabinet", (5.9, -0.94 - s, z0), (7.1, -0.35, 1.2), GREY, cell_m=0.2),
        Cylinder((7.5, -0.45, 0.34), 0.28, 0.35, colors=((170, 90, 60), (120, 60, 40))),
        Sphere((7.5, -0.45, 1.0), 0.36, colors=GREEN),
        # kitchen (x -1.44..8, y -5..-1.06)
        _box("counter", (0.5, -5.0 - s, z0), (5.5, -4.38, 0.9), ((230, 230, 225), (120, 120, 130)), cell_m=0.3),
        _box("wall_cupboard", (1.0, -5.0 - s, 1.5), (5.0, -4.62, 2.2), ((200, 80, 60), (230, 210, 190)), cell_m=0.25),
        _box("fridge", (7.2, -5.0 - s, z0), (8.0 + s, -4.2, 1.8), WHITE, cell_m=0.3),
        Sphere((2.0, -4.65, 0.9 + 0.12 - 0.01), 0.12, colors=((240, 140, 30), (200, 40, 40))),
        _box("table", (7.0, -3.4, z0), (8.0 + s, -1.6, 0.75), WOOD, cell_m=0.2),
        Cylinder((6.55, -2.1, 0.29), 0.18, 0.30, colors=FABRIC_RED),
        Cylinder((6.55, -2.9, 0.29), 0.18, 0.30, colors=FABRIC_RED),
        Cylinder((-1.05, -4.6, 0.34), 0.2, 0.35, colors=GREY),
        _box("cupboard", (0.3, -1.65, z0), (2.1, -1.06 + s, 0.9), ((60, 160, 70), (230, 210, 60)), cell_m=0.15),
    ]


HALL_SIZE_M = (16.0, 9.0, 3.0)
HALL_ROOMS = (
    HouseRoom("dining", (-8.0, -1.5 + WALL_HALF_M), (-2.5 - WALL_HALF_M, 4.5)),
    HouseRoom("lounge", (-2.5 + WALL_HALF_M, -1.5 + WALL_HALF_M), (2.5 - WALL_HALF_M, 4.5)),
    HouseRoom("office", (2.5 + WALL_HALF_M, -1.5 + WALL_HALF_M), (8.0, 4.5)),
    HouseRoom("hall", (-8.0, -4.5), (8.0, -1.5 - WALL_HALF_M)),
)
HALL_DOORWAYS = (
    Doorway(("hall", "dining"), (-5.5, -1.5), 1),
    Doorway(("dining", "lounge"), (-2.5, 1.5), 0),
    Doorway(("lounge", "office"), (2.5, 1.5), 0),
    Doorway(("office", "hall"), (5.5, -1.5), 1),
)
HALL_WALLS = (
    (1, -1.5, (-8.0, 8.0), ((200, 208, 220), (160, 170, 190))),
    (0, -2.5, (-1.5, 4.5), ((220, 204, 180), (190, 168, 140))),
    (0, 2.5, (-1.5, 4.5), ((204, 220, 196), (164, 190, 156))),
)
# Its walk: the dining room from its hall door, the lounge, the office, then west along the hall.
HALL_WALK_XY_M = np.array([
    (-5.5, 0.2), (-5.1, 1.2), (-3.5, 1.5), (-2.5, 1.5), (-1.5, 1.5), (-0.6, 2.3), (0.6, 2.3), (1.5, 1.5),
    (2.5, 1.5), (3.5, 1.5), (4.9, 1.2), (5.5, 0.2), (5.5, -0.5), (5.5, -1.5), (5.5, -2.5), (4.5, -3.0),
    (2.0, -3.0), (-1.0, -3.0), (-4.5, -3.0), (-5.5, -2.5), (-5.5, -1.5), (-5.5, -0.5),
])
HALL_LOOKS = ((1, 40.0, 0.9), (5, 45.0, 1.0), (10, -40.0, 0.9), (16, 35.0, 1.0), (18, -35.0, 0.9))


def hall_furniture() -> list[Primitive]:
    """What stands along the walls of each room of the hall layout (dining, lounge, office, hall, in
    that order). Every piece keeps at least 0.8 m from the walk's centre line (`house_walk`)."""
    s = _SINK_M
    z0 = -0.01
    return [
        # dining (x -8..-2.56, y -1.44..4.5)
        _box("dining_table", (-4.6, 2.8, z0), (-3.0, 3.8, 0.75), WOOD, cell_m=0.2),
        Cylinder((-3.8, 2.55, 0.24), 0.2, 0.25, colors=FABRIC_RED),
        _box("sideboard", (-8.0 - s, -1.2, z0), (-7.55, 0.8, 0.9), DARK_WOOD, cell_m=0.15),
        Sphere((-7.78, 0.4, 0.9 + 0.15 - 0.01), 0.15, colors=YELLOW),
        _box("cabinet", (-8.0 - s, 2.0, z0), (-7.6, 3.6, 1.9), WHITE, cell_m=0.25),
        Cylinder((-7.45, 4.0, 0.29), 0.25, 0.30, colors=((170, 90, 60), (120, 60, 40))),
        Sphere((-7.45, 4.0, 0.88), 0.32, colors=GREEN),
        _box("bench", (-6.5, 4.05, z0), (-5.0, 4.5 + s, 0.45), FABRIC_BLUE, cell_m=0.12, rounding_m=0.04),
        _box("shelf", (-2.95, 3.2, z0), (-2.56 + s, 4.4, 1.6), ((90, 60, 40), (200, 180, 140)), cell_m=0.2),
        _box("chest", (-4.5, -1.44 - s, z0), (-3.2, -0.9, 0.7), WOOD, cell_m=0.15),
        # lounge (x -2.44..2.44, y -1.44..4.5)
        _box("sofa", (-1.2, 4.0, z0), (1.2, 4.5 + s, 0.45), FABRIC_RED, cell_m=0.15, rounding_m=0.04),
        _box("tv_stand", (-1.0, -1.44 - s, z0), (1.0, -1.0, 0.5), DARK_WOOD, cell_m=0.15),
        _box("tv", (-0.6, -1.3, 0.5), (0.6, -1.2, 1.2), GREY, cell_m=0.1),
        _box("armchair", (-2.44 - s, 2.9, z0), (-1.6, 3.8, 0.8), FABRIC_BLUE, cell_m=0.12, rounding_m=0.06),
        _box("armchair", (1.6, 2.9, z0), (2.44 + s, 3.8, 0.8), FABRIC_BLUE, cell_m=0.12, rounding_m=0.06),
        Cylinder((2.0, -0.9, 0.34), 0.2, 0.35, colors=GREY),
        Sphere((2.0, -0.9, 0.95), 0.3, colors=GREEN),
        _box("bookcase", (-2.44 - s, -1.2, z0), (-2.06, 0.6, 1.9), ((90, 60, 40), (200, 180, 140)), cell_m=0.2),
        _box("coffee_table", (-0.6, 0.0, z0), (0.6, 0.7, 0.42), WOOD, cell_m=0.15),
        Sphere((0.0, 0.35, 0.42 + 0.12 - 0.01), 0.12, colors=((240, 140, 30), (200, 40, 40))),
        # office (x 2.56..8, y -1.44..4.5)
        _box("desk", (7.2, 1.5, z0), (8.0 + s, 3.1, 0.76), WOOD, cell_m=0.15),
        _box("monitor", (7.75, 2.0, 0.75), (7.85, 2.6, 1.15), GREY, cell_m=0.1),
        _box("bookcase", (3.0, 4.06, z0), (6.0, 4.5 + s, 2.0), DARK_WOOD, cell_m=0.25),
        _box("filing_cabinet", (2.56 - s, -1.2, z0), (3.2, -0.3, 1.2), GREY, cell_m=0.2),
        Cylinder((6.7, 2.3, 0.24), 0.22, 0.25, colors=FABRIC_RED),
        Cylinder((7.5, -0.9, 0.34), 0.28, 0.35, colors=((170, 90, 60), (120, 60, 40))),
        Sphere((7.5, -0.9, 1.0), 0.36, colors=GREEN),
        _box("printer_table", (2.56 - s, 3.0, z0), (3.3, 3.9, 0.8), WHITE, cell_m=0.2),
        Sphere((2.93, 3.45, 0.8 + 0.15 - 0.01), 0.15, colors=((40, 90, 200), (90, 200, 90))),
        # hall (x -8..8, y -4.5..-1.56)
        _box("shoe_cabinet", (-8.0 - s, -4.0, z0), (-7.6, -2.2, 1.0), WOOD, cell_m=0.15),
        Cylinder((-7.0, -4.1, 0.29), 0.25, 0.30, colors=((200, 190, 150), (150, 130, 90))),
        _box("bench", (-3.5, -4.5 - s, z0), (-1.5, -4.1, 0.45), DARK_WOOD, cell_m=0.15),
        _box("console", (-1.0, -2.0, z0), (1.0, -1.56 + s, 0.85), WHITE, cell_m=0.2),
        Sphere((0.0, -1.78, 0.85 + 0.12 - 0.01), 0.12, colors=YELLOW),
        _box("cupboard", (1.5, -4.5 - s, z0), (3.5, -4.05, 1.9), ((200, 80, 60), (230, 210, 190)), cell_m=0.25),
        _box("radiator", (-4.0, -1.8, 0.2), (-2.5, -1.56 + s, 0.8), WHITE, cell_m=0.1),
        Cylinder((7.4, -4.0, 0.9), 0.03, 0.9, colors=GREY),
        Sphere((7.4, -4.0, 1.85), 0.1, colors=FABRIC_BLUE),
        Cylinder((6.5, -4.2, 0.29), 0.15, 0.30, colors=FABRIC_RED),
    ]


@dataclass(frozen=True, eq=False)
class HouseLayout:
    """One floor plan and its walk. size_m (3,) the outer box (x, y, z) metres, centred on x = y = 0;
    rooms, doorways; walls: (normal axis, plane position, span (lo, hi), colours) per interior wall;
    furniture: a function giving its solids; walk_xy_m (K, 2): the walk's closed centre line (the
    first waypoint is the start); looks: (waypoint index, degrees to the left, width m of walk),
    where the head turns aside to look into a room."""

    name: str
    size_m: tuple[float, float, float]
    rooms: tuple[HouseRoom, ...]
    doorways: tuple[Doorway, ...]
    walls: tuple
    furniture: Callable[[], list[Primitive]]
    walk_xy_m: np.ndarray
    looks: tuple


class HouseScene(RoomScene):
    """RoomScene of a HouseLayout (default the ring): shell, `wall_solids` and the layout's furniture.

    layout: the HouseLayout; rooms: its HouseRoom floor rectangles by name; doorways: its Doorway gaps.
    """

    def __init__(self, layout: Optional["HouseLayout"] = None):
        layout = LAYOUTS[DEFAULT_LAYOUT] if layout is None else layout
        super().__init__(objects=wall_solids(layout) + layout.furniture(), room_size_m=layout.size_m)
        self.layout = layout
        self.rooms = {r.name: r for r in layout.rooms}
        self.doorways = layout.doorways

    def room_of(self, points_m: np.ndarray) -> np.ndarray:
        """(...,) object array: the name of the room whose floor rectangle holds each point, or ''."""
        p = np.asarray(points_m, dtype=np.float64)
        out = np.full(p.shape[:-1], "", dtype=object)
        for room in self.layout.rooms:
            out[room.contains(p)] = room.name
        return out


def house_layout(name: str) -> HouseLayout:
    """The HouseLayout called name (a key of LAYOUTS); ValueError naming the choices otherwise."""
    if name not in LAYOUTS:
        raise ValueError(f"unknown house layout {name!r}; the layouts are {', '.join(LAYOUTS)}")
    return LAYOUTS[name]


@lru_cache(maxsize=None)
def house_scene(layout: str = DEFAULT_LAYOUT) -> HouseScene:
    """The shared HouseScene of a layout (treat as read-only; its true meshes are cached per spacing)."""
    return HouseScene(house_layout(layout))


def house_true_mesh(spacing_m: float = 0.01, layout: str = DEFAULT_LAYOUT):
    """A layout's true surface (trimesh.Trimesh, scene frame, metres; the ring's is 647 m^2):
    marching cubes of the SDF at spacing_m, watertight, cached per spacing (a copy each call;
    RoomScene.true_mesh). Figures below are the ring's.

    At 1 cm (13.1 M faces, 6.5 M vertices; 3-4 min of one core, 5.5 GB at the peak) vertices lie
    on the surface to 16 nm (median) and 26 um (99th percentile), up to 3.7 mm only along creases
    where solids meet: enough to score a 5.86 mm map (or score with |sdf| of the map's vertices,
    exact). 2 cm: 3.3 M faces, 31 s, 1.5 GB. 4 mm would be about 82 M faces and more memory than
    a 24 GB machine has."""
    return house_scene(layout).true_mesh(spacing_m)


# The walk's centre line, a closed loop (x, y) through living -> bedroom -> study -> kitchen ->
# living; each doorway is crossed square on (a point 0.9-1 m before it, its centre, one after).
WALK_XY_M = np.array([
    (-4.75, -1.4), (-4.5, -0.45), (-4.5, 0.5), (-4.5, 1.45), (-4.3, 2.5), (-3.6, 3.0), (-2.6, 2.6), (-1.5, 2.5),
    (-0.5, 2.5), (1.5, 2.85), (3.9, 2.6), (5.0, 1.4), (4.5, 0.0), (4.5, -1.0), (4.5, -2.0), (3.3, -3.0),
    (0.5, -3.0), (-0.5, -3.0), (-1.5, -3.0), (-2.5, -3.0), (-4.0, -3.1), (-4.54, -2.92), (-4.86, -2.46),
    (-4.9, -1.95),
])
# Turns of the head away from the walking direction to look into a room: (waypoint index, degrees
# to the left, width in metres of walk), a Gaussian bump of the yaw offset centred on the waypoint.
LOOKS = ((3, 45.0, 0.9), (5, 35.0, 0.9), (9, -50.0, 1.0), (11, 40.0, 0.9), (14, 50.0, 0.9),
         (16, 40.0, 1.0), (20, 35.0, 0.9))
EYE_HEIGHT_M = 1.40
# After the loop the walk goes on this far along its start (metres): a loop is closed where the
# start is seen again, and a walk that only arrives back at its last frame gives no time to see it.
REVISIT_M = 3.0
PITCH_DEG = -10.0


RING = HouseLayout("ring", HOUSE_SIZE_M, ROOMS, DOORWAYS, WALLS, ring_furniture, WALK_XY_M, LOOKS)
HALL = HouseLayout("hall", HALL_SIZE_M, HALL_ROOMS, HALL_DOORWAYS, HALL_WALLS, hall_furniture, HALL_WALK_XY_M,
                   HALL_LOOKS)
LAYOUTS = {layout.name: layout for layout in (RING, HALL)}
# What tools/make_house.py writes beside a walk's frames: {"layout", "seed", "reverse", "frames"}.
HOUSE_INFO_FILE = "house.json"


def layout_of_folder(folder) -> str:
    """The layout name a make_house.py folder was rendered from (its HOUSE_INFO_FILE), or the ring
    for a folder without one (written before there were layouts)."""
    info = Path(folder) / HOUSE_INFO_FILE
    return json.loads(info.read_text())["layout"] if info.is_file() else DEFAULT_LAYOUT


def walk_plan(reverse: bool = False, layout: str = DEFAULT_LAYOUT) -> tuple[np.ndarray, tuple]:
    """(waypoints (K, 2), looks) of a layout's walk, or of the same loop the other way round from the
    same start (the ring: living -> kitchen -> study -> bedroom -> living), each look at its waypoint
    turned to the other side of the walk, so that it still looks into the same room."""
    plan = house_layout(layout)
    if not reverse:
        return plan.walk_xy_m, plan.looks
    k = len(plan.walk_xy_m)
    return (np.vstack([plan.walk_xy_m[:1], plan.walk_xy_m[:0:-1]]),
            tuple(((k - i) % k, -deg, w) for i, deg, w in plan.looks))


def _centre_line(waypoints: np.ndarray, n_dense: int = 20000):
    """Dense samples of the periodic spline through waypoints (K, 2): (s (M,) arc length m, xy
    (M, 2), heading (M,) rad unwrapped, curvature (M,) 1/m, waypoint arc lengths (K,))."""
    from scipy.interpolate import CubicSpline  # here: vkfusion.synthetic imports without it

    pts = np.vstack([waypoints, waypoints[:1]])
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    spline = CubicSpline(knots, pts, bc_type="periodic")
    u = np.linspace(0.0, knots[-1], n_dense + 1)
    xy, d1, d2 = spline(u), spline(u, 1), spline(u, 2)
    speed = np.linalg.norm(d1, axis=1)
    s = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * np.diff(u))])
    curvature = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
    heading = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    return s, xy, heading, curvature, np.interp(knots[:-1], u, s)


def _periodic_gap(s: np.ndarray, centre: float, length: float) -> np.ndarray:
    return (s - centre + length / 2) % length - length / 2


def house_walk(n_frames: int = 1800, fps: float = 30.0, seed: int = 0, revisit_m: float = REVISIT_M,
               reverse: bool = False, layout: str = DEFAULT_LAYOUT) -> np.ndarray:
    """(n_frames, 4, 4) float64 camera-to-world poses (scene frame; camera x right, y down, z
    forward): one hand-held loop through every room of `house_scene(layout)`, back to the start and
    on along the way it began for revisit_m metres, seeing the first room again as it was first seen.

    The ring's centre line (WALK_XY_M, 28.9 m; the hall's HALL_WALK_XY_M is 29.9 m) plus revisit_m (default 3 m) is walked in n_frames / fps
    seconds: at the defaults 0.53 m/s median, 0.74 m/s on straight stretches, 0.33 m/s through
    doorways and tight bends, at most 50 degrees/s of turn; the centre keeps 0.46 m from every solid
    (the doorway jambs). The camera looks along the walk, 10 degrees down (+-4), turning up to 55
    degrees aside at LOOKS to look into a room, its eye 1.40 m high (+-8 cm), with a mild
    `trajectory.hand_shake` (3 mm, 0.2 degrees, 0.8-2.5 Hz; seed picks it). reverse: the loop the
    other way round (`walk_plan`). layout: a key of LAYOUTS.
    """
    if int(n_frames) != n_frames or n_frames < 2:
        raise ValueError(f"n_frames must be an integer >= 2, got {n_frames!r}")
    waypoints, looks = walk_plan(reverse, layout)
    s, xy, heading, curvature, s_knots = _centre_line(waypoints)
    length = s[-1]
    if not 0.0 <= revisit_m < length:
        raise ValueError(f"revisit_m must be in [0, {length:.1f}) m, got {revisit_m!r}")
    near_door = sum(np.exp(-(np.linalg.norm(xy - d.centre_xy_m, axis=1) / 0.8) ** 2) for d in house_layout(layout).doorways)
    slowness = 1.0 + 0.6 * np.minimum(near_door, 1.0) + 0.4 * np.minimum(curvature, 1.5)
    clock = np.concatenate([[0.0], np.cumsum((slowness[1:] + slowness[:-1]) / 2 * np.diff(s))])
    s2, clock2 = np.concatenate([s, s[1:] + length]), np.concatenate([clock, clock[1:] + clock[-1]])  # two laps
    end = np.interp(length + revisit_m, s2, clock2)
    s_frame = np.interp(np.arange(n_frames) / n_frames * end, clock2, s2)
    phase = 2 * np.pi * s_frame / length
    on_lap = s_frame % length
    yaw = np.interp(on_lap, s, heading)
    for k, degrees, width_m in looks:
        yaw += np.deg2rad(degrees) * np.exp(-0.5 * (_periodic_gap(s_frame, s_knots[k], length) / width_m) ** 2)
    pitch = np.deg2rad(PITCH_DEG + 4.0 * np.sin(5 * phase + 0.7))
    eye = np.column_stack([np.interp(on_lap, s, xy[:, 0]), np.interp(on_lap, s, xy[:, 1]),
                           EYE_HEIGHT_M + 0.08 * np.sin(3 * phase)])
    poses = np.stack([look_at(e, e + _look_dir(a, b)) for e, a, b in zip(eye, yaw, pitch)])
    return hand_shake(poses, seed, fps, trans_m=0.003, rot_deg=0.2, band_hz=(0.8, 2.5))


# Kinect-like noise as the fast-motion sequences have it, depth measured to 5 m.
HOUSE_NOISE = replace(FAST_MOTION_NOISE, depth_max_m=5.0)
# Exact depth, but still nothing beyond 5 m.
HOUSE_CLEAN = NoiseModel(axial=False, angle_term=False, lateral=False, quantize=False, grazing_dropout=False,
                         missing_fraction=0.0, depth_min_m=0.0, depth_max_m=5.0)


def house_sequence(width: int = 640, height: int = 480, n_frames: int = 1800, seed: int = 0,
                   noise: Optional[NoiseModel] = HOUSE_NOISE, fps: float = 30.0,
                   reverse: bool = False, layout: str = DEFAULT_LAYOUT) -> SyntheticSequence:
    """SyntheticSequence of `house_scene(layout)` along `house_walk(n_frames, fps, seed, reverse=reverse,
    layout=layout)`, colour frames,
    depth float32 metres with 0 = invalid. noise: HOUSE_NOISE (Kinect-like, 0.4-5 m) by default;
    None gives exact depth, still invalid beyond 5 m (HOUSE_CLEAN). Default intrinsics
    (fx = fy = 525 * width / 640, centred principal point: TUM's default camera at 640x480)."""
    return SyntheticSequence(n_frames=n_frames, width=width, height=height, seed=seed, fps=fps,
                             noise=HOUSE_CLEAN if noise is None else noise, scene=house_scene(layout),
                             trajectory=house_walk(n_frames, fps, seed, reverse=reverse, layout=layout))
