"""vkfusion.synthetic.trajectory: the fast hand-held paths of the tracking tests (fast_orbit,
wall_walk, corridor_walk) and the scenes they walk through."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.synthetic.scene import CORRIDOR_SIZE_M, PLAIN_RGB, corridor_scene, wall_room_scene
from vkfusion.synthetic.trajectory import corridor_walk, fast_orbit, wall_walk
from vkfusion.tracking.health import rotation_angle_deg


def _steps(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    r = np.array([rotation_angle_deg(a[:3, :3].T @ b[:3, :3]) for a, b in zip(poses[:-1], poses[1:])])
    return t, r


def test_seed_0_is_the_plain_circle():
    poses = fast_orbit(10)
    np.testing.assert_allclose(poses[0][:3, 3], [0.0, -2.0, 1.3], atol=1e-12)
    t, _ = _steps(poses)
    np.testing.assert_allclose(t, 2 * 2.0 * np.sin(np.deg2rad(0.5)), rtol=1e-9)  # chord of 1 degree
    assert np.allclose(np.linalg.det(poses[:, :3, :3]), 1.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_seeds_vary_within_a_hand_held_pace(seed):
    poses = fast_orbit(300, seed=seed)
    t, r = _steps(poses)
    assert 0.029 < t.min() and t.max() < 0.040, (t.min(), t.max())  # about 1 m/s at 30 fps
    assert 0.6 < r.min() and r.max() < 1.3, (r.min(), r.max())
    assert not np.allclose(poses, fast_orbit(300, seed=seed + 1))
    np.testing.assert_array_equal(poses, fast_orbit(300, seed=seed))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wall_walk_keeps_to_its_circle_facing_out(seed):
    poses = wall_walk(300, seed=seed)
    t, r = _steps(poses)
    np.testing.assert_allclose(t, 0.034, rtol=1e-3)  # 1 m/s at 30 fps
    assert 1.0 < r.min() and r.max() < 1.3, (r.min(), r.max())
    centre = poses[:, :3, 3]
    radius = np.linalg.norm(centre[:, :2], axis=1)
    assert 1.6 < radius.min() and radius.max() < 1.8
    outward = np.sum(poses[:, :2, 2] * centre[:, :2], axis=1) / radius  # optical axis towards the walls
    assert np.all(outward > 0.3)
    assert np.all(wall_room_scene().sdf(centre) > 0.3)  # never within 30 cm of a wall or the furniture


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_corridor_walk_goes_down_the_corridor_looking_about(seed):
    poses = corridor_walk(300, seed=seed)
    t, _ = _steps(poses)
    assert 0.034 <= t.min() and t.max() < 0.040
    x = poses[:, 0, 3]
    assert np.all(np.diff(x) > 0) and x[-1] < CORRIDOR_SIZE_M[0] / 2 - 0.3  # stays inside the corridor
    heading = np.degrees(np.arctan2(poses[:, 1, 2], poses[:, 0, 2]))
    assert 30.0 < np.max(np.abs(heading)) < 36.0  # the head turns up to 35 degrees to either side
    assert np.all(corridor_scene().sdf(poses[:, :3, 3]) > 0.3)


def test_corridor_is_plain():
    colours = corridor_scene().color(np.array([[0.0, 0.999, 1.5], [3.0, -0.999, 0.5], [1.0, 0.0, 0.001]]))
    assert {tuple(c) for c in colours} <= {tuple(c) for c in PLAIN_RGB}
