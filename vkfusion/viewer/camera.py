"""Viewer cameras and the matrices that tie GL drawing to TSDFVolume.render / raycast images.

World = the fusion world (first camera frame, metres). Vision cameras: x right, y down, z forward.
GL eye space: x right, y up, -z forward. Window depth is the standard GL mapping with glDepthRange
[0, 1]: far (z - near) / ((far - near) z) for eye depth z, the convention of `TSDFVolume.render`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..camera import Intrinsics


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not (n > 0 and math.isfinite(n)):
        raise ValueError(f"{name} must be a finite non-zero vector, got {v!r}")
    return v / n


def look_at_matrix(eye_m, target_m, up) -> np.ndarray:
    """(4, 4) float64 world -> GL eye transform (gluLookAt)."""
    eye = np.asarray(eye_m, dtype=np.float64)
    f = _unit(np.asarray(target_m, dtype=np.float64) - eye, "target_m - eye_m")
    s = _unit(np.cross(f, np.asarray(up, dtype=np.float64)), "up x forward")
    u = np.cross(s, f)
    M = np.eye(4)
    M[0, :3], M[1, :3], M[2, :3] = s, u, -f
    M[:3, 3] = -M[:3, :3] @ eye
    return M


def perspective(fov_y_deg: float, aspect: float, near_m: float, far_m: float) -> np.ndarray:
    """(4, 4) float64 gluPerspective projection of GL eye space."""
    if not (0 < near_m < far_m and 0 < fov_y_deg < 180 and aspect > 0):
        raise ValueError(f"bad perspective: fov {fov_y_deg}, aspect {aspect}, near {near_m}, far {far_m}")
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2)
    P = np.zeros((4, 4))
    P[0, 0], P[1, 1] = f / aspect, f
    P[2, 2], P[2, 3] = (far_m + near_m) / (near_m - far_m), 2 * far_m * near_m / (near_m - far_m)
    P[3, 2] = -1.0
    return P


def pinhole_projection(intr: Intrinsics, near_m: float, far_m: float) -> np.ndarray:
    """(4, 4) float64 clip transform of *vision* camera coordinates for a pinhole camera.

    Pixel (u, v) of the image (row 0 = top, pixel centres at integers) lands on GL window pixel
    (u, H - 1 - v); window depth is the standard mapping of camera z (see module docstring).
    """
    if not 0 < near_m < far_m:
        raise ValueError(f"need 0 < near_m < far_m, got {near_m}, {far_m}")
    W, H = intr.width, intr.height
    P = np.zeros((4, 4))
    P[0, 0], P[0, 2] = 2 * intr.fx / W, 2 * (intr.cx + 0.5) / W - 1
    P[1, 1], P[1, 2] = -2 * intr.fy / H, 1 - 2 * (intr.cy + 0.5) / H
    P[2, 2], P[2, 3] = (far_m + near_m) / (far_m - near_m), -2 * far_m * near_m / (far_m - near_m)
    P[3, 2] = 1.0
    return P


def window_depth(z_m: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """GL window depth (float32, same shape) of camera z in metres; 1.0 where z <= 0 or outside [near, far]."""
    z = np.asarray(z_m, dtype=np.float64)
    inside = (z >= near_m) & (z <= far_m)
    safe = np.where(inside, z, far_m)
    return np.where(inside, far_m * (safe - near_m) / ((far_m - near_m) * safe), 1.0).astype(np.float32)


@dataclass(frozen=True)
class ViewCamera:
    """A graphics look-at camera (the arguments of `TSDFVolume.render`).

    eye_m, target_m: (3,) world metres; up: (3,) world direction; fov_y_deg: vertical field of
    view; width, height: image pixels; near_m, far_m: clip distances in metres.
    """

    eye_m: tuple
    target_m: tuple
    up: tuple
    fov_y_deg: float
    width: int
    height: int
    near_m: float = 0.05
    far_m: float = 12.0

    def view_matrix(self) -> np.ndarray:
        """(4, 4) world -> GL eye."""
        return look_at_matrix(self.eye_m, self.target_m, self.up)

    def projection(self) -> np.ndarray:
        """(4, 4) GL eye -> clip, matching the window depth of `TSDFVolume.render`."""
        return perspective(self.fov_y_deg, self.width / self.height, self.near_m, self.far_m)

    def view_projection(self) -> np.ndarray:
        """(4, 4) world -> clip."""
        return self.projection() @ self.view_matrix()


def tracked_camera(intr: Intrinsics, T_world_cam: np.ndarray, width: int, height: int,
                   near_m: float = 0.05, far_m: float = 12.0) -> ViewCamera:
    """The look-at camera at a tracked pose with the depth camera's vertical field of view.

    The principal point is taken as the image centre (render() has no off-centre projection).
    """
    T = np.asarray(T_world_cam, dtype=np.float64)
    eye = T[:3, 3]
    fov = math.degrees(2 * math.atan(intr.height / (2 * abs(intr.fy))))
    return ViewCamera(tuple(eye), tuple(eye + T[:3, 2]), tuple(-T[:3, 1]), fov, int(width), int(height),
                      near_m, far_m)


def first_view_box(intr: Intrinsics, depth_min_m: float, depth_max_m: float) -> tuple[np.ndarray, np.ndarray]:
    """World box (lo, hi) of what the first camera can fuse (the world is its frame): its frustum
    between the depth limits. The viewer aims at it while the sparse map has no block yet."""
    corners = []
    for z in (depth_min_m, depth_max_m):
        for u in (-0.5, intr.width - 0.5):
            for v in (-0.5, intr.height - 0.5):
                corners.append(((u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z))
    c = np.array(corners)
    return c.min(axis=0), c.max(axis=0)


class OrbitCamera:
    """Free camera orbiting `target_m`: yaw/pitch in degrees about world `up`, distance in metres.

    drag(dx, dy) turns by 0.3 degrees per pixel, scroll(steps) scales the distance by 0.9 per step.
    """

    def __init__(self, target_m=(0.0, 0.0, 1.5), up=(0.0, -1.0, 0.0), distance_m: float = 3.0,
                 yaw_deg: float = 0.0, pitch_deg: float = 25.0, fov_y_deg: float = 50.0) -> None:
        self.target_m = np.asarray(target_m, dtype=np.float64)
        self.up = _unit(np.asarray(up, dtype=np.float64), "up")
        self.distance_m, self.yaw_deg, self.pitch_deg, self.fov_y_deg = distance_m, yaw_deg, pitch_deg, fov_y_deg
        helper = np.array([0.0, 0.0, -1.0]) if abs(self.up[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        self._back = _unit(helper - self.up * (helper @ self.up), "orbit reference")

    def aim_at(self, lo_m, hi_m) -> None:
        """Orbit the centre of the box lo_m..hi_m from 1.2 times its largest edge."""
        lo, hi = np.asarray(lo_m, dtype=np.float64), np.asarray(hi_m, dtype=np.float64)
        self.target_m = (lo + hi) / 2.0
        self.distance_m = float(np.clip(1.2 * np.max(hi - lo), 0.2, 20.0))

    def drag(self, dx_px: float, dy_px: float) -> None:
        self.yaw_deg = (self.yaw_deg - 0.3 * dx_px) % 360.0
        self.pitch_deg = float(np.clip(self.pitch_deg + 0.3 * dy_px, -85.0, 85.0))

    def scroll(self, steps: float) -> None:
        self.distance_m = float(np.clip(self.distance_m * 0.9 ** steps, 0.2, 20.0))

    def eye_m(self) -> np.ndarray:
        """(3,) world position of the eye."""
        yaw, pitch = math.radians(self.yaw_deg), math.radians(self.pitch_deg)
        side = np.cross(self.up, self._back)
        horiz = math.cos(yaw) * self._back + math.sin(yaw) * side
        return self.target_m + self.distance_m * (math.cos(pitch) * horiz + math.sin(pitch) * self.up)

    def camera(self, width: int, height: int) -> ViewCamera:
        return ViewCamera(tuple(self.eye_m()), tuple(self.target_m), tuple(self.up), self.fov_y_deg,
                          int(width), int(height), 0.05, max(12.0, 3 * self.distance_m))
