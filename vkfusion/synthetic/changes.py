"""Scenes that change while the camera looks: an object removed halfway, a person walking through.

`ChangingSequence` is a SyntheticSequence whose scene is a function of the frame index
(`scene_at(i)`); everything else (noise, colour, poses, ground truth) is as SyntheticSequence.
`removed_object_sequence` puts a chair-sized box (0.45 x 0.45 x 0.8 m) on the default room's floor
for the first half of a full orbit and takes it away for the second half, so that the camera sees
its place again from the other side. `moving_object_sequence` has a person-sized box
(0.5 x 0.3 x 1.75 m) walk across the room in front of a camera at one end of it, then stand still
at the far side. Scene coordinates as vkfusion.synthetic.scene (z up, floor z = 0).
"""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from .noise import NoiseModel
from .primitives import Box
from .render import Render, render
from .scene import RoomScene, default_objects
from .sequence import MIN_CLEARANCE_M, SyntheticSequence
from .trajectory import look_at

CHAIR_CENTRE_M = (0.95, -0.55, 0.39)  # on the floor (sunk 1 cm), clear of the default objects
CHAIR_HALF_M = (0.225, 0.225, 0.40)
PERSON_HALF_M = (0.25, 0.15, 0.875)
PERSON_X_M = 1.15  # the person walks along y at this x ...
PERSON_Y_M = (-1.05, 1.05)  # ... from the first y to the second, then stands
PERSON_COLORS = ((170, 60, 150), (60, 90, 200))


def chair() -> Box:
    """The removed object: a chair-sized box on the floor."""
    return Box("chair", CHAIR_CENTRE_M, CHAIR_HALF_M, cell_m=0.15, colors=((200, 120, 40), (90, 50, 20)))


def person_at(y_m: float) -> Box:
    """The moving object: a person-sized box standing at (PERSON_X_M, y_m) on the floor."""
    return Box("person", (PERSON_X_M, y_m, PERSON_HALF_M[2] - 0.01), PERSON_HALF_M, cell_m=0.2,
               colors=PERSON_COLORS)


class ChangingSequence(SyntheticSequence):
    """SyntheticSequence of a scene that changes: scene_at(i) is frame i's RoomScene (the first
    frame's is `scene`). Other arguments as SyntheticSequence."""

    def __init__(self, scene_at: Callable[[int], RoomScene], n_frames: int, trajectory: np.ndarray,
                 width: int = 320, height: int = 240, seed: int = 0,
                 noise: Optional[NoiseModel] = NoiseModel()) -> None:
        self.scene_at = scene_at
        super().__init__(n_frames=n_frames, width=width, height=height, seed=seed, noise=noise,
                         trajectory=trajectory, scene=scene_at(0))

    def _check_clearance(self) -> None:
        for i in range(self.n_frames):
            clearance = float(self.scene_at(i).sdf(self._poses[i:i + 1, :3, 3])[0])
            if clearance < MIN_CLEARANCE_M:
                raise ValueError(f"camera centre of frame {i} is {clearance:.3f} m from the surface "
                                 f"(needs >= {MIN_CLEARANCE_M} m in free space)")

    def render(self, index: int) -> Render:
        i = self._index(index)
        return render(self.scene_at(i), self.intrinsics, self._poses[i])


def full_orbit(n_frames: int) -> np.ndarray:
    """(n, 4, 4) one turn round the default room's objects (1.5 x 1.05 m ellipse, 1.45 m high),
    looking at their centre, starting on the -y side."""
    poses = []
    for i in range(n_frames):
        a = -np.pi / 2 + 2 * np.pi * i / n_frames
        eye = np.array([1.5 * np.cos(a), 1.05 * np.sin(a), 1.45 + 0.05 * np.sin(3 * a)])
        poses.append(look_at(eye, np.array([0.15 * np.cos(2 * a), 0.1 * np.sin(a), 0.3])))
    return np.stack(poses)


def removed_object_sequence(n_frames: int = 240, width: int = 320, height: int = 240, seed: int = 0,
                            noise: Optional[NoiseModel] = NoiseModel()) -> ChangingSequence:
    """The default room with `chair()` on the floor for frames [0, n_frames // 2), without it after,
    along `full_orbit`."""
    with_chair = RoomScene(objects=[*default_objects(), chair()])
    without = RoomScene()
    half = n_frames // 2
    return ChangingSequence(lambda i: with_chair if i < half else without, n_frames, full_orbit(n_frames),
                            width, height, seed, noise)


def person_y_m(index: int, n_frames: int) -> float:
    """Where the person of `moving_object_sequence` stands in frame `index`: walking from
    PERSON_Y_M[0] to PERSON_Y_M[1] over the first 60 % of the frames, then still."""
    s = min(index / (0.6 * n_frames), 1.0)
    return PERSON_Y_M[0] + s * (PERSON_Y_M[1] - PERSON_Y_M[0])


def end_view(n_frames: int) -> np.ndarray:
    """(n, 4, 4) a camera at the room's -x end, 1.5 m high, panning +-25 degrees across it."""
    poses = []
    for i in range(n_frames):
        a = 2 * np.pi * i / n_frames
        yaw = np.deg2rad(25.0) * np.sin(a)
        eye = np.array([-1.6 + 0.1 * np.sin(2 * a), 0.1 * np.cos(a), 1.5])
        poses.append(look_at(eye, eye + np.array([np.cos(yaw), np.sin(yaw), -0.22])))
    return np.stack(poses)


def moving_object_sequence(n_frames: int = 160, width: int = 320, height: int = 240, seed: int = 0,
                           noise: Optional[NoiseModel] = NoiseModel()) -> ChangingSequence:
    """The default room with `person_at(person_y_m(i))` walking across it (`end_view` camera)."""
    base = default_objects()
    return ChangingSequence(lambda i: RoomScene(objects=[*base, person_at(person_y_m(i, n_frames))]), n_frames,
                            end_view(n_frames), width, height, seed, noise)
