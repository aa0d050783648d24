"""vkfusion.synthetic.trajectory.fast_orbit: the fast hand-held circles of the tracking tests."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.synthetic.trajectory import fast_orbit
from vkfusion.tracking_health import rotation_angle_deg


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
