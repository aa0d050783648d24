"""Deterministic synthetic RGB-D sequences of the analytic room.

Poses are camera-to-world in scene coordinates (see `scene`: z up, floor z = 0, origin at the
floor centre), camera x right, y down, z forward. A fusion system that takes the first camera as
its world sees poses `seq.poses_cam0` (= inverse(T_scene_cam0) @ poses); scene-frame geometry maps
into that world with `inverse(seq.T_scene_cam0)` (see `true_mesh_cam0`, `floor_plane_cam0`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Optional, Union

import numpy as np
import trimesh

from ..camera import Intrinsics
from ..frame import Frame
from ..se3 import check_rigid, inverse
from . import trajectory
from .noise import NoiseModel
from . import lighting
from .lighting import CameraLight, ExposureChange
from .render import Render, ray_lengths, render
from .scene import FAST_MOTION_ROOM_M, RoomScene, default_scene

MIN_CLEARANCE_M = 0.05


@dataclass(frozen=True)
class FailureSpec:
    """A tracking-failure event: a depth dropout burst followed by a jump of the camera path.

    Frames start .. start + length - 1 (the burst) keep each depth pixel with probability
    keep_fraction (0 = all invalid); colour is unchanged and their poses follow the original path.
    From frame `resume` = start + length on, every pose is J @ T_original(i), where J is the world
    rigid motion that moves the camera at `resume` by jump_m along its own x axis (or
    jump_dir_cam) and yaws it by jump_deg about the world up axis through its centre
    (`trajectory.jump_transform`), so the path resumes rigidly offset by the jump.
    """

    start: int
    length: int = 10
    keep_fraction: float = 0.05
    jump_m: float = 0.15
    jump_deg: float = 10.0
    jump_dir_cam: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.start < 1 or self.length < 1:
            raise ValueError(f"FailureSpec needs start >= 1 and length >= 1, got {self.start}, {self.length}")
        if not 0.0 <= self.keep_fraction <= 1.0:
            raise ValueError(f"keep_fraction must be in [0, 1], got {self.keep_fraction}")

    @property
    def resume(self) -> int:
        """First frame after the burst (the first jumped pose)."""
        return self.start + self.length

    def in_burst(self, index: int) -> bool:
        return self.start <= index < self.resume


TrajectoryArg = Union[str, np.ndarray]


class SyntheticSequence:
    """`n_frames` RGB-D frames of `scene` (default RoomScene) along a camera trajectory.

    trajectory: "orbit" (hand-held orbit about the objects, ~1 cm and ~0.3 deg per frame at
        30 fps, objects 1-3 m away), "static" (orbit's first pose, no jitter) or an
        (n_frames, 4, 4) array of camera-to-world poses in scene coordinates.
    noise: NoiseModel applied to rendered depth, or None for exact depth.
    intrinsics: default fx = fy = 525 * width / 640, principal point ((width-1)/2, (height-1)/2);
        when given, width and height are taken from it.
    light: a CameraLight that shades the colour (None: unlit albedo); exposure: an ExposureChange
        of the recorded colour (None: fixed exposure).
    Frame i is a pure function of (constructor arguments, i): its noise generator is seeded with
    (seed, 0, i), the burst mask with (seed, 2, i), the trajectory jitter with (seed, 1).
    """

    def __init__(self, n_frames: int = 60, width: int = 640, height: int = 480, seed: int = 0,
                 noise: Optional[NoiseModel] = NoiseModel(), trajectory: TrajectoryArg = "orbit",
                 fps: float = 30.0, failure: Optional[FailureSpec] = None,
                 scene: Optional[RoomScene] = None, intrinsics: Optional[Intrinsics] = None,
                 light: Optional[CameraLight] = None, exposure: Optional[ExposureChange] = None):
        if int(n_frames) != n_frames or n_frames < 1:
            raise ValueError(f"n_frames must be a positive integer, got {n_frames!r}")
        if int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if not fps > 0.0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.n_frames, self.seed, self.fps = int(n_frames), int(seed), float(fps)
        self.noise, self.failure = noise, failure
        self.light, self.exposure = light, exposure
        self.scene = default_scene() if scene is None else scene
        self.intrinsics = intrinsics or Intrinsics(width, height, 525.0 * width / 640, 525.0 * width / 640,
                                                   (width - 1) / 2, (height - 1) / 2)
        base = self._base_poses(trajectory)
        self._poses = self._apply_failure(base)
        self._check_clearance()

    def _base_poses(self, traj: TrajectoryArg) -> np.ndarray:
        if isinstance(traj, str):
            if traj not in trajectory.TRAJECTORIES:
                raise ValueError(f"unknown trajectory {traj!r}; choose from {sorted(trajectory.TRAJECTORIES)}")
            rng = np.random.default_rng([self.seed, 1])
            return trajectory.TRAJECTORIES[traj](self.n_frames, self.fps, rng)
        poses = np.asarray(traj, dtype=np.float64)
        if poses.shape != (self.n_frames, 4, 4):
            raise ValueError(f"trajectory array has shape {poses.shape}, expected ({self.n_frames}, 4, 4)")
        return np.stack([check_rigid(f"trajectory[{i}]", T) for i, T in enumerate(poses)])

    def _apply_failure(self, base: np.ndarray) -> np.ndarray:
        f = self.failure
        if f is None:
            return base
        if f.resume >= self.n_frames:
            raise ValueError(f"failure burst ends at frame {f.resume}, needs n_frames > {f.resume}")
        J = trajectory.jump_transform(base[f.resume], f.jump_m, f.jump_deg, f.jump_dir_cam)
        poses = base.copy()
        poses[f.resume:] = J @ base[f.resume:]
        return poses

    def _check_clearance(self) -> None:
        clearance = self.scene.sdf(self._poses[:, :3, 3])
        bad = np.flatnonzero(clearance < MIN_CLEARANCE_M)
        if bad.size:
            raise ValueError(f"camera centre of frame {bad[0]} is {clearance[bad[0]]:.3f} m from the surface "
                             f"(needs >= {MIN_CLEARANCE_M} m in free space)")

    def __len__(self) -> int:
        return self.n_frames

    def __repr__(self) -> str:
        K = self.intrinsics
        return (f"SyntheticSequence(n_frames={self.n_frames}, {K.width}x{K.height}, seed={self.seed}, "
                f"fps={self.fps}, noise={'on' if self.noise else 'off'}, failure={self.failure})")

    @property
    def poses(self) -> np.ndarray:
        """(N, 4, 4) float64 camera-to-world ground truth in scene coordinates (a copy)."""
        return self._poses.copy()

    @property
    def T_scene_cam0(self) -> np.ndarray:
        """(4, 4) pose of frame 0 in the scene: maps first-camera (fusion world) points to the scene."""
        return self._poses[0].copy()

    @property
    def poses_cam0(self) -> np.ndarray:
        """(N, 4, 4) ground-truth poses relative to frame 0 (frame 0 is the identity)."""
        return inverse(self._poses[0]) @ self._poses

    def timestamp_s(self, index: int) -> float:
        return self._index(index) / self.fps

    def _index(self, index: int) -> int:
        i = int(index)
        if not -self.n_frames <= i < self.n_frames:
            raise IndexError(f"frame {index} out of range for a {self.n_frames}-frame sequence")
        return i % self.n_frames

    def render(self, index: int) -> Render:
        """Clean render (depth, albedo, normals, incidence, labels) of frame `index`."""
        return render(self.scene, self.intrinsics, self._poses[self._index(index)])

    def frame(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(depth_m (H, W) float32 metres with 0 = invalid, color (H, W, 3) uint8 RGB,
        T_world_cam (4, 4) float64 in scene coordinates, timestamp_s float) of frame `index`."""
        i = self._index(index)
        view = self.render(i)
        if self.noise is None:
            depth = view.depth_m.astype(np.float32)
        else:
            depth = self.noise.apply(view.depth_m, view.cos_incidence, self.intrinsics,
                                     np.random.default_rng([self.seed, 0, i]))
        if self.failure is not None and self.failure.in_burst(i):
            keep = np.random.default_rng([self.seed, 2, i]).random(depth.shape) < self.failure.keep_fraction
            depth = np.where(keep, depth, np.float32(0.0))
        return depth, self._color(view, i), self._poses[i].copy(), i / self.fps

    def _color(self, view: Render, index: int) -> np.ndarray:
        """The recorded colour of a view: albedo, lit and exposed as the sequence says."""
        if self.light is None and self.exposure is None:
            return view.color
        shading = None
        if self.light is not None:
            distance = view.depth_m * ray_lengths(self.intrinsics).reshape(view.depth_m.shape)
            shading = self.light.shading(distance, view.cos_incidence)
        gain, bias = (1.0, 0.0) if self.exposure is None else self.exposure.gain_bias(index)
        return lighting.apply(view.color, shading, gain, bias)

    def as_frame(self, index: int) -> Frame:
        """Frame `index` as a `vkfusion.Frame` (ground truth in scene coordinates)."""
        depth, color, T, stamp = self.frame(index)
        return Frame(index=self._index(index), timestamp_s=stamp, depth_m=depth, color=color, T_world_cam_gt=T)

    def __iter__(self) -> Iterator[Frame]:
        return (self.as_frame(i) for i in range(self.n_frames))

    def true_mesh_cam0(self, spacing_m: float = 0.01) -> trimesh.Trimesh:
        """The scene's true surface expressed in the first camera's frame (the fusion world)."""
        return self.scene.true_mesh(spacing_m).apply_transform(inverse(self._poses[0]))

    def floor_plane_cam0(self) -> tuple[np.ndarray, float]:
        """Floor plane (n (3,), d) in the first camera's frame: n . x + d = 0, n pointing up."""
        n, d = self.scene.floor_plane
        T = inverse(self._poses[0])
        n_cam = T[:3, :3] @ n
        return n_cam, float(d - n_cam @ T[:3, 3])


# Kinect-like axial noise, 0.5 % of pixels missing at random, grazing dropout beyond 83 degrees,
# depth measured to 6 m: the held-out fast hand-held sequences as the tracking issue describes them.
FAST_MOTION_NOISE = NoiseModel(missing_fraction=0.005, grazing_angle_deg=83.0, depth_max_m=6.0)


def fast_motion_sequence(poses: np.ndarray, width: int, height: int, seed: int,
                         failure: Optional[FailureSpec] = None, scene: Optional[RoomScene] = None,
                         light: Optional[CameraLight] = None,
                         exposure: Optional[ExposureChange] = None) -> SyntheticSequence:
    """`scene` (default: the 5 x 5 x 3 m room with the default objects) seen along `poses` (e.g.
    trajectory.fast_orbit) with FAST_MOTION_NOISE, its colour lit and exposed as given."""
    scene = RoomScene(room_size_m=FAST_MOTION_ROOM_M) if scene is None else scene
    return SyntheticSequence(n_frames=len(poses), width=width, height=height, seed=seed, trajectory=poses,
                             scene=scene, noise=FAST_MOTION_NOISE, failure=failure, light=light, exposure=exposure)
