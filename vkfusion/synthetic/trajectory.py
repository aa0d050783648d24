"""Camera paths in scene coordinates (z up), as (N, 4, 4) float64 camera-to-world poses.

Camera frame: x right, y down, z forward (optical axis).
"""
from __future__ import annotations

import numpy as np

from ..se3 import exp_so3, inverse
from ..tracking.health import rotation_angle_deg

UP = np.array([0.0, 0.0, 1.0])
ORBIT_TARGET_M = np.array([0.0, 0.0, 0.30])
ORBIT_AXES_M = (1.6, 1.1)
ORBIT_HEIGHT_M = 1.30
ORBIT_RATE_RAD_S = 0.15
ORBIT_START_RAD = -np.pi / 2


def look_at(eye_m, target_m, up=UP) -> np.ndarray:
    """(4, 4) camera-to-world pose at eye_m looking at target_m, image 'up' towards `up`."""
    eye = np.asarray(eye_m, dtype=np.float64)
    z = np.asarray(target_m, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = eye
    return T


class Jitter:
    """Smooth hand-held shake: per axis, three sinusoids (0.5-2 Hz) with seeded phases/frequencies.

    Translation amplitude 3 mm and rotation amplitude 0.25 deg per sinusoid.
    """

    def __init__(self, rng: np.random.Generator, trans_m: float = 0.003, rot_deg: float = 0.25):
        self.freq_hz = rng.uniform(0.5, 2.0, size=(2, 3, 3))
        self.phase = rng.uniform(0.0, 2 * np.pi, size=(2, 3, 3))
        self.amp = np.array([trans_m, np.deg2rad(rot_deg)])

    def __call__(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(translation (3,) metres in world, rotation vector (3,) radians in camera frame) at t_s."""
        s = np.sin(2 * np.pi * self.freq_hz * t_s + self.phase).sum(axis=2)
        return self.amp[0] * s[0], self.amp[1] * s[1]


def orbit_pose(t_s: float, jitter: Jitter) -> np.ndarray:
    """Pose at time t_s on the default orbit: an ellipse about the objects with slow breathing.

    The camera circles the objects (1.1-1.75 m horizontally from the room centre, 1.2-1.4 m high,
    starting on the -y side looking towards +y) at about 0.26 m/s and 9 deg/s, aiming at a slowly
    wandering point near the objects' centre, plus hand-held jitter.
    """
    phi = ORBIT_START_RAD + ORBIT_RATE_RAD_S * t_s
    scale = 1.0 + 0.08 * np.sin(0.35 * t_s)
    eye = np.array([ORBIT_AXES_M[0] * scale * np.cos(phi), ORBIT_AXES_M[1] * scale * np.sin(phi),
                    ORBIT_HEIGHT_M + 0.10 * np.sin(0.5 * t_s)])
    target = ORBIT_TARGET_M + 0.08 * np.array([np.sin(0.23 * t_s), np.sin(0.31 * t_s + 1.0), 0.0])
    shake_m, shake_rad = jitter(t_s)
    T = look_at(eye + shake_m, target)
    T[:3, :3] = T[:3, :3] @ exp_so3(shake_rad)
    return T


def orbit(n_frames: int, fps: float, rng: np.random.Generator) -> np.ndarray:
    """(n_frames, 4, 4) default hand-held orbit sampled at `fps`."""
    jitter = Jitter(rng)
    return np.stack([orbit_pose(i / fps, jitter) for i in range(n_frames)])


def static(n_frames: int, fps: float, rng: np.random.Generator) -> np.ndarray:
    """(n_frames, 4, 4) the orbit's first pose, without jitter, repeated (a tripod camera)."""
    still = Jitter(rng, trans_m=0.0, rot_deg=0.0)
    return np.repeat(orbit_pose(0.0, still)[None], n_frames, axis=0)


def fast_orbit(n_frames: int, seed: int = 0, radius_m: float = 2.0, step_deg: float = 1.0,
               eye_height_m: float = 1.3, target_m=(0.0, 0.0, 0.5)) -> np.ndarray:
    """(n_frames, 4, 4) a fast hand-held circle about target_m (about 1 m/s at 30 fps for the
    defaults: 2 m x 1 degree = 3.5 cm per frame), looking at it. seed > 0 varies the walk the way
    hand-held orbits vary: the start angle, the step (0.85-1.0 degrees), the radius (+-10 %), and
    a slow bob of the eye (+-10 cm) and of the target (+-15 cm)."""
    rng = np.random.default_rng(seed)
    start, bob, phase = -np.pi / 2, 0.0, rng.uniform(0.0, 2 * np.pi, 2)
    if seed > 0:
        start = rng.uniform(0.0, 2 * np.pi)
        step_deg = step_deg * rng.uniform(0.85, 1.0)
        radius_m = radius_m * rng.uniform(0.9, 1.1)
        bob = 1.0
    poses = []
    for i in range(n_frames):
        a = start + np.deg2rad(step_deg) * i
        eye = [radius_m * np.cos(a), radius_m * np.sin(a), eye_height_m + bob * 0.1 * np.sin(0.05 * i + phase[0])]
        target = np.asarray(target_m, np.float64) + bob * 0.15 * np.array([np.sin(0.03 * i + phase[1]),
                                                                           np.cos(0.04 * i + phase[1]), 0.0])
        poses.append(look_at(eye, target))
    return np.stack(poses)


def _look_dir(yaw_rad: float, pitch_rad: float) -> np.ndarray:
    """Unit world direction with heading yaw_rad (from +x towards +y) and elevation pitch_rad."""
    return np.array([np.cos(pitch_rad) * np.cos(yaw_rad), np.cos(pitch_rad) * np.sin(yaw_rad), np.sin(pitch_rad)])


def corridor_walk(n_frames: int, seed: int = 0, step_m: float = 0.034, start_x_m: float = -6.0,
                  eye_height_m: float = 1.5, look_around_deg: float = 35.0) -> np.ndarray:
    """(n_frames, 4, 4) a brisk walk along +x down the middle of a corridor (`scene.corridor_scene`),
    from 1 m inside its -x end (300 frames cover 10 m): step_m per frame (0.034 = 1 m/s at 30 fps),
    swaying +-25 cm across it and bobbing +-3 cm in height with the steps,
    looking ahead with the head turned up to look_around_deg to either side (about 1.4 degrees per
    frame at most) and 8 degrees down. seed picks the phases of the sway and the head turn."""
    phase = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, 3)
    poses = []
    for i in range(n_frames):
        eye = np.array([start_x_m + step_m * i, 0.25 * np.sin(0.05 * i + phase[0]),
                        eye_height_m + 0.03 * np.sin(0.3 * i + phase[1])])
        yaw = np.deg2rad(look_around_deg) * np.sin(0.04 * i + phase[2])
        poses.append(look_at(eye, eye + _look_dir(yaw, np.deg2rad(-8.0))))
    return np.stack(poses)


def wall_walk(n_frames: int, seed: int = 0, step_m: float = 0.034, radius_m: float = 1.7,
              eye_height_m: float = 1.4, outward_deg: float = 40.0) -> np.ndarray:
    """(n_frames, 4, 4) a brisk walk around a room centred on x = y = 0, on a circle of radius_m
    (1.7 m: 0.8 m from the walls of a 5 m room at the closest), facing the walls: the view is turned
    outward_deg from the walking direction and 25 degrees down, so the nearest wall (0.8-2 m away)
    fills much of it, with the floor and what stands along the wall; step_m per frame (1 m/s at 30 fps: 1.15 degrees of turn per frame). seed > 0 picks the start
    angle and a +-5 % radius."""
    rng = np.random.default_rng(seed)
    start = -np.pi / 2
    if seed > 0:
        start, radius_m = rng.uniform(0.0, 2 * np.pi), radius_m * rng.uniform(0.95, 1.05)
    poses = []
    for i in range(n_frames):
        a = start + step_m * i / radius_m
        eye = np.array([radius_m * np.cos(a), radius_m * np.sin(a), eye_height_m])
        heading = a + np.pi / 2 - np.deg2rad(outward_deg)  # walking direction (counter-clockwise) turned out
        poses.append(look_at(eye, eye + _look_dir(heading, np.deg2rad(-25.0))))
    return np.stack(poses)


def hand_shake(poses: np.ndarray, seed: int, fps: float = 30.0, trans_m: float = 0.012, rot_deg: float = 0.8,
               band_hz=(2.0, 5.0)) -> np.ndarray:
    """(n, 4, 4) poses shaken the way a hand-held camera shakes: in the camera frame, each axis of
    the translation and of the rotation vector gets a sum of three sinusoids of frequencies drawn
    from band_hz, amplitudes 0.5-1 x trans_m (metres) or rot_deg (degrees) and random phases.

    A constant-velocity prior at 30 fps misses by the acceleration times dt^2, so a miss of 1 cm
    needs about 9 m/s^2 and one of 0.5 degrees about 450 degrees/s^2: the defaults (peaks of
    +-2-3 cm and +-1.5-2 degrees at 2-5 Hz, 10-18 m/s^2) make it miss by 0.6-1.5 cm and 0.5-1 degree
    on nearly every frame (`prior_miss`). seed picks the frequencies, amplitudes and phases."""
    rng = np.random.default_rng(seed)
    t = np.arange(len(poses)) / fps

    def signal(amplitude: float) -> np.ndarray:
        f = rng.uniform(band_hz[0], band_hz[1], (3, 3))
        phase = rng.uniform(0.0, 2 * np.pi, (3, 3))
        a = amplitude * rng.uniform(0.5, 1.0, (3, 3))
        return np.sum(a * np.sin(2 * np.pi * f * t[:, None, None] + phase), axis=2)

    dp, dr = signal(trans_m), signal(np.deg2rad(rot_deg))
    out = np.array(poses, dtype=np.float64, copy=True)
    for i, T in enumerate(poses):
        out[i, :3, :3] = T[:3, :3] @ exp_so3(dr[i])
        out[i, :3, 3] = T[:3, 3] + T[:3, :3] @ dp[i]
    return out


def sudden_turn(poses: np.ndarray, start: int, frames: int, deg_per_frame: float) -> np.ndarray:
    """(n, 4, 4) poses with a turn no motion prior predicts: from frame `start` the camera turns
    about its own vertical (y) axis by an extra deg_per_frame for `frames` frames, then back at the
    same rate, and follows `poses` again. A constant-velocity prior misses by deg_per_frame where
    the turn starts and by twice that where it reverses (TUM fr1's hand-held turns: 3-4 degrees a
    frame)."""
    offsets = np.zeros(len(poses))
    for k in range(1, 2 * frames + 1):
        if start + k - 1 < len(poses):
            offsets[start + k - 1] = deg_per_frame * (k if k <= frames else 2 * frames - k)
    out = np.array(poses, dtype=np.float64, copy=True)
    for i, deg in enumerate(offsets):
        out[i, :3, :3] = poses[i, :3, :3] @ exp_so3([0.0, np.radians(deg), 0.0])
    return out


def prior_miss(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far the constant-velocity prior (the last frame-to-frame motion applied again) lands from
    each pose 2..n-1: ((n - 2,) metres, (n - 2,) degrees)."""
    miss_m, miss_deg = [], []
    for k in range(2, len(poses)):
        predicted = poses[k - 1] @ inverse(poses[k - 2]) @ poses[k - 1]
        E = inverse(predicted) @ poses[k]
        miss_m.append(np.linalg.norm(E[:3, 3]))
        miss_deg.append(rotation_angle_deg(E[:3, :3]))
    return np.asarray(miss_m), np.asarray(miss_deg)


TRAJECTORIES = {"orbit": orbit, "static": static}


def jump_transform(T_world_cam: np.ndarray, jump_m: float, jump_deg: float, dir_cam=(1.0, 0.0, 0.0)) -> np.ndarray:
    """World-frame rigid jump J (4, 4) about the camera centre of T_world_cam.

    J translates by jump_m along the unit camera-frame direction dir_cam (expressed in the world
    through T_world_cam's rotation) and rotates by jump_deg about the world up axis through the
    camera centre, so J @ T_world_cam sits jump_m away, yawed by jump_deg.
    """
    c = T_world_cam[:3, 3]
    d = T_world_cam[:3, :3] @ np.asarray(dir_cam, dtype=np.float64)
    d /= np.linalg.norm(d)
    R = exp_so3(np.deg2rad(jump_deg) * UP)
    J = np.eye(4)
    J[:3, :3] = R
    J[:3, 3] = c + jump_m * d - R @ c
    return J
