"""Procedural albedo patterns: pure functions of surface coordinates, returning (..., 3) uint8 RGB."""
from __future__ import annotations

import numpy as np

# Per room face (-x, +x, -y, +y walls, floor, ceiling): two checker colours and a cell size (m).
ROOM_FACES = (
    ((170, 190, 220), (120, 140, 190), 0.5),
    ((220, 190, 160), (180, 140, 110), 0.5),
    ((190, 220, 180), (140, 180, 130), 0.5),
    ((230, 220, 150), (190, 170, 90), 0.5),
    ((205, 185, 150), (120, 90, 60), 0.3),
    ((240, 240, 235), (215, 215, 210), 1.0),
)
_CELL_OFFSET = 0.2371
# Which two room coordinates span each face (x, y, z indices).
_FACE_AXES = ((1, 2), (1, 2), (0, 2), (0, 2), (0, 1), (0, 1))


def _pick(parity: np.ndarray, color_a, color_b) -> np.ndarray:
    a = np.asarray(color_a, dtype=np.uint8)
    b = np.asarray(color_b, dtype=np.uint8)
    return np.where(parity[..., None], a, b)


def checker2(u: np.ndarray, v: np.ndarray, color_a, color_b) -> np.ndarray:
    """Checkerboard with unit cells in (u, v), offset by 0.2371 cell so that surfaces at integer
    coordinates (room faces, box faces) do not flicker between colours."""
    return _pick((np.floor(u + _CELL_OFFSET) + np.floor(v + _CELL_OFFSET)) % 2 == 0, color_a, color_b)


def checker3(p: np.ndarray, color_a, color_b) -> np.ndarray:
    """3-D checkerboard with unit cells in p (..., 3), offset so faces at integer p stay one colour."""
    q = np.floor(p + _CELL_OFFSET)
    return _pick((q[..., 0] + q[..., 1] + q[..., 2]) % 2 == 0, color_a, color_b)


def room_albedo(p_corner: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Albedo of room points p_corner (..., 3), metres from the room's min corner, on faces (...,)."""
    out = np.zeros(p_corner.shape[:-1] + (3,), dtype=np.uint8)
    for k, ((ca, cb, cell), (i, j)) in enumerate(zip(ROOM_FACES, _FACE_AXES)):
        sel = face == k
        if np.any(sel):
            q = p_corner[sel]
            out[sel] = checker2(q[:, i] / cell, q[:, j] / cell, ca, cb)
    return out
