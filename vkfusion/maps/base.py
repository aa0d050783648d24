"""TSDFMap: what KinectFusion, the viewer, the AR demo and the CLI use of a map, dense or sparse.

A map stores a truncated signed distance function on cubic voxels: TSDF values normalised to
[-1, 1] (positive in front of the surface, +1 and weight 0 where never observed), weights that are
running sums capped at max_weight, optionally an RGB colour per voxel. Both maps integrate with the
same per-voxel rule (shaders/include/tsdf_update.glsl) and predict the surface the same way
(`raycast`, `render`). Subclasses: `TSDFVolume` (a dense box) and `SparseTSDFVolume` (voxel
blocks allocated where depth is observed).

The pipeline side (KinectFusion records a whole frame into one command stream): `record_integrate`
and `record_raycast` take native buffers; after the submission finishes, `finish_integration()`
says whether the integration is complete or must be recorded again (the sparse map grew).
"""
from __future__ import annotations

import os
from abc import ABC, abstractmethod
from typing import Any, Optional, Union

import numpy as np

from .. import _native
from ..camera import Intrinsics
from ..engine import default_context
from ..se3 import check_rigid
from ..voxel_grid import pack_colors, unpack_colors

WEIGHTINGS = ("constant", "cos_depth")
RENDER_MODES = ("shaded", "normals", "color")
PathLike = Union[str, "os.PathLike[str]"]


class TSDFMap(ABC):
    """The interface and the shared host side of both maps (see the module docstring)."""

    kind: str = ""  # "dense" or "sparse"

    def __init__(self, device=None) -> None:
        self._ctx = default_context(device)
        self._stream = _native.CommandStream(self._ctx)
        self._inputs: dict[tuple[int, int], tuple] = {}
        self._raycast_targets: dict[tuple[int, int], object] = {}
        self._render_targets: dict[tuple[int, int], object] = {}
        self.last_stage_ms: dict[str, float] = {}
        self.last_render_eye_depth_m: Optional[np.ndarray] = None

    # -- what a map is ----------------------------------------------------------------------
    @property
    @abstractmethod
    def voxel_size_m(self) -> float:
        """Edge of one cubic voxel in metres."""

    @property
    @abstractmethod
    def truncation_m(self) -> float: ...

    @property
    @abstractmethod
    def max_weight(self) -> float: ...

    @property
    @abstractmethod
    def has_color(self) -> bool: ...

    @property
    @abstractmethod
    def memory_bytes(self) -> int:
        """Bytes of device memory the map holds."""

    @property
    def host_blocks(self) -> int:
        """Blocks held in host memory, off the device (a streamed map); 0 for maps that do not stream."""
        return 0

    @abstractmethod
    def bounds_m(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """World box (lo (3,), hi (3,)) metres that holds every observed voxel, None when empty."""

    @abstractmethod
    def summary(self) -> dict[str, Any]:
        """Map figures for summary.json: map, voxel_size_m, map_memory_bytes and the map's own."""

    @abstractmethod
    def extract_mesh(self, min_weight: float = 0.0):
        """Triangle mesh of the zero level set (GPU marching cubes) as a trimesh.Trimesh; cells with
        a corner of weight <= min_weight (in [0, max_weight), 0 = observed at all) are left out."""

    @abstractmethod
    def save(self, path: PathLike) -> None:
        """Write the map to an .npz file (`load` reads it back)."""

    @abstractmethod
    def tsdf_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z) float32 TSDF of the voxels whose centres are origin + (i + 0.5) * voxel_size_m,
        origin = origin_m rounded to the nearest voxel corner; +1 where never observed."""

    @abstractmethod
    def weight_region(self, origin_m, shape) -> np.ndarray:
        """(X, Y, Z) float32 weights of the voxels of `tsdf_region` (0 = never observed)."""

    # -- the pipeline side ------------------------------------------------------------------
    @abstractmethod
    def record_integrate(self, stream, depth_m, color, width: int, height: int, intrinsics, T_world_cam,
                         weighting) -> None: ...

    @abstractmethod
    def record_raycast(self, stream, targets, intrinsics, T_world_cam, min_depth_m: float, max_depth_m: float,
                       hint_depth_m=None, hint_window_m: float = 0.0) -> None: ...

    @abstractmethod
    def record_render(self, stream, targets, camera, mode, light_dir, headlight) -> None: ...

    @abstractmethod
    def record_reset(self, stream) -> None: ...

    def finish_integration(self) -> bool:
        """After a recorded integration's submission: True when it is complete; False when it must
        be recorded again (the sparse map grew to fit the frame)."""
        return True

    def prepare_view(self, intrinsics, T_world_cam: np.ndarray, max_depth_m: float,
                     depth_m=None) -> dict[str, float]:
        """Before recording an integration or raycast from T_world_cam up to camera depth
        max_depth_m (depth_m: the view's measured depth image, or a callable giving it, when there
        is one): the sparse map brings back the blocks the view can reach from host memory (and
        makes room); the dense map holds everything already. Returns ms spent per step."""
        return {}

    @property
    def absorbs_after_integration(self) -> bool:
        """True when the coming integration must be followed by absorb_new_blocks() before the
        map is read (the sparse map with blocks in host memory)."""
        return False

    def absorb_new_blocks(self) -> dict[str, float]:
        """After an integration (finish_integration True) that followed prepare_view: folds the
        stored copies of blocks it allocated afresh into them (vkfusion.maps.streaming). Returns
        the ms spent ({"swap_in": ..., "swap_out": ...: room made during the integration}, each
        only when it ran)."""
        return {}

    # -- GPU work ---------------------------------------------------------------------------
    def _run(self, record) -> None:
        self._stream.begin()
        record(self._stream)
        self._stream.submit()
        self._stream.wait()
        self.last_stage_ms = dict(self._stream.stage_ms)

    def reset(self) -> None:
        """Forget everything observed (every voxel back to TSDF +1, weight 0, colour 0)."""
        self._run(self.record_reset)

    def _input_buffers(self, width: int, height: int):
        key = (width, height)
        if key not in self._inputs:
            n = width * height * 4
            self._inputs[key] = (_native.Buffer(self._ctx, n, "upload", "map depth_m"),
                                 _native.Buffer(self._ctx, n, "upload", "map color") if self.has_color else None)
        return self._inputs[key]

    def integrate(self, depth_m: np.ndarray, intrinsics: Intrinsics, T_world_cam: np.ndarray,
                  color: Optional[np.ndarray] = None, weighting: str = "constant") -> None:
        """Fuse one depth image (projective z difference sdf = depth - z_cam, Curless–Levoy average).

        depth_m: (H, W) float32 metres along the optical axis, finite, >= 0; 0 = invalid.
        intrinsics: Intrinsics of the image (H, W must match). T_world_cam: (4, 4) rigid camera pose.
        color: optional (H, W, 3) uint8 RGB, averaged into voxels with |sdf| <= truncation_m
            (ignored when the map has no colour). weighting: "constant" (w_obs = 1) or
            "cos_depth" (w_obs = |cos θ| / depth_m, 1 for a fronto-parallel surface at 1 m on the
            optical axis; pixels on the image border or next to invalid depth are skipped).
        Rule (both maps): every voxel of the bricks / blocks the image's truncation band reaches
        whose centre projects to a valid pixel with sdf >= -truncation_m is averaged with
        min(sdf / truncation_m, 1): the band, and free space in front of it inside those bricks.
        """
        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics must be a vkfusion.Intrinsics, got {type(intrinsics).__name__}")
        depth_m = intrinsics.check_depth("depth_m", depth_m)
        T = check_rigid("T_world_cam", T_world_cam)
        if weighting not in WEIGHTINGS:
            raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
        rgba = None if color is None else pack_colors(check_color(color, intrinsics))
        stage_ms = self.prepare_view(intrinsics, T, float(depth_m.max()), depth_m)
        depth_buf, color_buf = self._input_buffers(intrinsics.width, intrinsics.height)
        depth_buf.upload(depth_m)
        use_color = rgba is not None and color_buf is not None
        if use_color:
            color_buf.upload(rgba)
        while True:
            self._run(lambda s: self.record_integrate(
                s, depth_buf, color_buf if use_color else None, intrinsics.width, intrinsics.height,
                intrinsics.as_array(), T.astype(np.float32).ravel(), getattr(_native.Weighting, weighting)))
            for k, v in self.last_stage_ms.items():
                stage_ms[k] = stage_ms.get(k, 0.0) + v
            if self.finish_integration():
                break
        for k, v in self.absorb_new_blocks().items():
            stage_ms[k] = stage_ms.get(k, 0.0) + v
        self.last_stage_ms = stage_ms

    def _targets(self, cache: dict, kind, width: int, height: int):
        if (width, height) not in cache:
            cache[(width, height)] = kind(self._ctx, width, height)
        return cache[(width, height)]

    def raycast(self, intrinsics: Intrinsics, T_world_cam: np.ndarray, min_depth_m: float = 0.0,
                max_depth_m: float = float("inf"), depth_hint_m: Optional[np.ndarray] = None,
                hint_window_m: float = 0.1):
        """Predicted surface seen by a vision pinhole camera -> (vertex_map, normal_map, depth_m).

        vertex_map, normal_map: (H, W, 3) float32, world frame (metres / unit normals), NaN where no
        surface. depth_m: (H, W) float32 camera z in metres, 0 where no surface. Hits are limited to
        camera z in [min_depth_m, max_depth_m]; unobserved voxels are unknown space, not surface.
        depth_hint_m: optional (H, W) float32 depth measured from this pose (0 = none); each ray then
        searches only camera z within hint_window_m metres of its own hint (where that is 0, of the
        nearest hint in its 3x3 neighbourhood) and has no surface where that has none. This is the prediction for tracking
        right after integrating that depth: the model surface then lies within about one
        truncation of the measurement.
        """
        if not isinstance(intrinsics, Intrinsics):
            raise ValueError(f"intrinsics must be a vkfusion.Intrinsics, got {type(intrinsics).__name__}")
        T = check_rigid("T_world_cam", T_world_cam)
        lo, hi = float(min_depth_m), float(max_depth_m)
        if not (np.isfinite(lo) and lo >= 0 and hi > lo):
            raise ValueError(f"need 0 <= min_depth_m < max_depth_m, got {min_depth_m!r}, {max_depth_m!r}")
        hint = None
        if depth_hint_m is not None:
            if not (np.isfinite(hint_window_m) and hint_window_m > 0):
                raise ValueError(f"hint_window_m must be a positive number of metres, got {hint_window_m!r}")
            hint, _ = self._input_buffers(intrinsics.width, intrinsics.height)
            hint.upload(intrinsics.check_depth("depth_hint_m", depth_hint_m))
        self.prepare_view(intrinsics, T, hi)
        t = self._targets(self._raycast_targets, _native.RaycastTargets, intrinsics.width, intrinsics.height)
        self._run(lambda s: self.record_raycast(s, t, intrinsics.as_array(), T.astype(np.float32).ravel(), lo, hi,
                                                hint, float(hint_window_m)))
        return download_maps(t)

    def render(self, eye_m, target_m, up=(0.0, 1.0, 0.0), fov_y_deg: float = 60.0, width: int = 640,
               height: int = 480, near_m: float = 0.1, far_m: float = 10.0, mode: str = "shaded",
               light_dir=None):
        """Render with a graphics look-at camera (x right, y towards `up`, vertical fov in degrees).

        Returns (image, depth): image (height, width, 3) uint8, row 0 = top, black where no surface;
        mode "shaded" = greyscale Lambertian 0.2 + 0.8 max(0, n.l) (light_dir: world direction
        towards the light, None = headlight from the eye), "normals" = (n + 1) / 2 * 255 of world
        normals, "color" = colour of the voxel containing the hit (needs color=True).
        depth: (height, width) float32 OpenGL window depth in [0, 1] of the standard perspective
        projection with near_m / far_m (far (z - near) / ((far - near) z), z = eye depth), 1.0 where
        no surface. Surfaces outside eye depth [near_m, far_m] are not drawn. The linear eye depth
        of the last render is `last_render_eye_depth_m` ((H, W) float32 metres, 0 = none).
        """
        cam = look_at(eye_m, target_m, up, fov_y_deg, near_m, far_m)
        if mode not in RENDER_MODES:
            raise ValueError(f"mode must be one of {RENDER_MODES}, got {mode!r}")
        if mode == "color" and not self.has_color:
            raise ValueError("mode 'color' needs a map created with color=True")
        headlight = light_dir is None
        light = (0.0, 0.0, 1.0) if headlight else unit("light_dir", light_dir)
        for name, v in (("width", width), ("height", height)):
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        t = self._targets(self._render_targets, _native.RenderTargets, int(width), int(height))
        self._run(lambda s: self.record_render(s, t, cam, getattr(_native.RenderMode, mode), light, headlight))
        n = int(width) * int(height)
        rgba = t.image.download(n * 4).view(np.uint32).reshape(int(height), int(width))
        self.last_render_eye_depth_m = t.raycast.depth_m.download(n * 4).view(np.float32).reshape(rgba.shape)
        return unpack_colors(rgba), t.gl_depth.download(n * 4).view(np.float32).reshape(rgba.shape)

    # -- shared helpers ---------------------------------------------------------------------
    def _region_origin(self, origin_m, shape) -> tuple[np.ndarray, tuple[int, int, int]]:
        """(integer world voxel index of the region's first voxel, shape) for tsdf_region & co."""
        origin = np.asarray(vec3("origin_m", origin_m))
        dims = check_resolution(shape, "shape")
        return np.round(origin / self.voxel_size_m).astype(np.int64), dims


def check_color(color, intr: Intrinsics) -> np.ndarray:
    if not isinstance(color, np.ndarray) or color.dtype != np.uint8 or color.ndim != 3 or color.shape[2] != 3:
        raise ValueError(f"color must be an (H, W, 3) uint8 array, got "
                         f"{getattr(color, 'dtype', type(color).__name__)} {getattr(color, 'shape', '')}")
    intr.check_image("color", color)
    return color


def vec3(name: str, value) -> tuple[float, float, float]:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return tuple(float(x) for x in a)


def check_resolution(value, name: str = "resolution") -> tuple[int, int, int]:
    r = (value,) * 3 if np.isscalar(value) else tuple(value)
    if len(r) != 3 or any(int(n) != n or n < 1 for n in r):
        raise ValueError(f"{name} must be a positive int or 3 positive ints, got {value!r}")
    return tuple(int(n) for n in r)


def unit(name: str, value) -> tuple[float, float, float]:
    v = np.array(vec3(name, value))
    n = np.linalg.norm(v)
    if n == 0:
        raise ValueError(f"{name} must be non-zero")
    return tuple(float(x) for x in v / n)


def look_at(eye_m, target_m, up, fov_y_deg, near_m, far_m) -> "_native.LookAtCamera":
    cam = _native.LookAtCamera()
    cam.eye_m, cam.target_m, cam.up = vec3("eye_m", eye_m), vec3("target_m", target_m), vec3("up", up)
    f = np.subtract(cam.target_m, cam.eye_m)
    if np.linalg.norm(f) == 0:
        raise ValueError("target_m must differ from eye_m")
    if np.linalg.norm(np.cross(f / np.linalg.norm(f), unit("up", up))) < 1e-6:
        raise ValueError("up must not be parallel to target_m - eye_m")
    if not (0 < float(fov_y_deg) < 180):
        raise ValueError(f"fov_y_deg must be in (0, 180), got {fov_y_deg!r}")
    if not (np.isfinite(near_m) and np.isfinite(far_m) and 0 < near_m < far_m):
        raise ValueError(f"need 0 < near_m < far_m (finite), got {near_m!r}, {far_m!r}")
    cam.fov_y_deg, cam.near_m, cam.far_m = float(fov_y_deg), float(near_m), float(far_m)
    return cam


def download_maps(t):
    h, w = t.height, t.width
    n = w * h
    vertex = t.vertex_w.download(n * 16).view(np.float32).reshape(h, w, 4)
    normal = t.normal_w.download(n * 16).view(np.float32).reshape(h, w, 4)
    depth = t.depth_m.download(n * 4).view(np.float32).reshape(h, w).copy()
    valid = vertex[..., 3] == 1.0
    vertex = np.where(valid[..., None], vertex[..., :3], np.nan).astype(np.float32)
    normal = np.where(valid[..., None], normal[..., :3], np.nan).astype(np.float32)
    return vertex, normal, depth
