"""The degeneracy-aware solve (vkfusion.tracking.degeneracy.solve_constrained): which directions
the geometry leaves free, and that the increment leaves them alone. Tolerances: float64 solves of
well-posed systems agree to 1e-9 relative."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.tracking.degeneracy import solve_constrained


def point_to_plane_system(points: np.ndarray, normals: np.ndarray, x_true: np.ndarray, centre=np.zeros(3)):
    """(A, b) of the linearised point-to-plane error of `points` on planes with `normals`, moved by
    the small twist x_true about `centre`: r = n . (x_rot x (p - c) + x_trans), J = [(p - c) x n, n]."""
    J = np.concatenate([np.cross(points - centre, normals), normals], axis=1)
    r = -J @ x_true
    return J.T @ J, J.T @ r


def plane_points(rng, n: int, normal, offset_m: float, spread_m: float = 1.0):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [0.3, 0.5, 0.8])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    uv = rng.uniform(-spread_m, spread_m, (n, 2))
    return normal * offset_m + uv[:, :1] * a + uv[:, 1:] * b, np.tile(normal, (n, 1))


def test_a_well_posed_system_is_solved_whole():
    rng = np.random.default_rng(0)
    p = rng.uniform(-1, 1, (400, 3)) + (0, 0, 2)
    n = rng.standard_normal((400, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    x_true = np.array([0.01, -0.02, 0.005, 0.03, -0.01, 0.02])
    A, b = point_to_plane_system(p, n, x_true)
    s = solve_constrained(A, b, 400, 0.003)
    assert len(s.weak_directions) == 0 and s.condition_number < 100
    np.testing.assert_allclose(s.x, x_true, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s.x, np.linalg.solve(A, -b), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("scale", [0.1, 1.0, 10.0])
def test_a_single_plane_leaves_its_in_plane_motions_free(scale):
    """A wall z = 2 (normal -z): tz, wx and wy are fixed, tx, ty and wz (the rotation about its
    normal) are not; the increment is exact in the first and zero in the others, at any scale (the
    rotations are made unit-free by the scene's lever arm)."""
    rng = np.random.default_rng(1)
    p, n = plane_points(rng, 500, (0, 0, -1), -2.0 * scale, spread_m=scale)
    x_true = np.array([0.01, -0.02, 0.03, 0.04 * scale, -0.05 * scale, 0.02 * scale])
    A, b = point_to_plane_system(p, n, x_true)
    s = solve_constrained(A, b, 500, 0.003)
    assert s.weak_directions.shape == (3, 6)
    free = np.zeros((3, 6))
    free[0, 2] = free[1, 3] = free[2, 4] = 1.0  # wz, tx, ty
    # the weak directions span exactly {wz, tx, ty}: projecting those onto them keeps their length
    np.testing.assert_allclose(np.linalg.norm(s.weak_directions @ free.T, axis=0), 1.0, atol=1e-9)
    np.testing.assert_allclose(s.x[[0, 1, 5]], x_true[[0, 1, 5]], rtol=1e-9)
    np.testing.assert_allclose(s.x[[2, 3, 4]], 0.0, atol=1e-12)
    lever = np.sqrt(np.mean(np.sum(np.cross(p, n) ** 2, axis=1)))  # RMS |(p - c) x n|: the docstring's L
    assert s.length_scale_m == pytest.approx(lever, rel=1e-9)


def test_a_corridor_leaves_its_axis_free_and_relief_along_it_fixes_it():
    """Floor, ceiling and walls parallel to x leave tx free (and nothing else); a door frame across
    the corridor (normals along x) on a tenth of the points constrains it again."""
    rng = np.random.default_rng(2)
    parts = [plane_points(rng, 300, nrm, off, 3.0) for nrm, off in
             (((0, 0, 1), -1.3), ((0, 0, -1), -1.3), ((0, 1, 0), -1.0), ((0, -1, 0), -1.0))]
    p = np.concatenate([q for q, _ in parts])
    n = np.concatenate([m for _, m in parts])
    x_true = np.array([0.002, -0.003, 0.004, 0.03, 0.01, -0.02])
    A, b = point_to_plane_system(p, n, x_true)
    s = solve_constrained(A, b, len(p), 0.003)
    assert len(s.weak_directions) == 1
    assert abs(s.weak_directions[0, 3]) > 0.999  # tx
    assert abs(s.x[3]) < 1e-12
    door, door_n = plane_points(rng, 120, (-1, 0, 0), -2.0, 1.0)
    A, b = point_to_plane_system(np.concatenate([p, door]), np.concatenate([n, door_n]), x_true)
    s = solve_constrained(A, b, len(p) + len(door), 0.003)
    assert len(s.weak_directions) == 0
    np.testing.assert_allclose(s.x, x_true, rtol=1e-9, atol=1e-12)


def test_the_ratios_decide_what_is_held_and_what_is_reported():
    A = np.diag([1.0, 1.0, 1.0, 1.0, 0.002, 1e-4])
    b = np.ones(6)
    s = solve_constrained(A, b, 100, 0.003)
    assert (len(s.weak_directions), s.free_directions) == (2, 2)
    np.testing.assert_allclose(s.x, [-1, -1, -1, -1, 0, 0])
    s = solve_constrained(A, b, 100, 3e-4, weak_ratio=0.003)  # tz held, ty solved but reported weak
    assert (len(s.weak_directions), s.free_directions) == (2, 1)
    np.testing.assert_allclose(np.abs(s.weak_directions), np.eye(6)[[5, 4]])  # weakest first
    np.testing.assert_allclose(s.x, [-1, -1, -1, -1, -500, 0])
    s = solve_constrained(A, b, 100, 0.0)
    assert len(s.weak_directions) == 0
    np.testing.assert_allclose(s.x, -b / np.diag(A))
    assert s.condition_number == pytest.approx(1e4)


@pytest.mark.parametrize("A, b, inliers", [
    (np.eye(6), np.ones(6), 5),  # fewer than 6 inliers
    (np.eye(6), np.full(6, np.nan), 100),
    (np.full((6, 6), np.inf), np.ones(6), 100),
    (np.zeros((6, 6)), np.zeros(6), 100),  # nothing associated
    (np.diag([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]), np.ones(6), 100),  # no translation constrained at all
])
def test_singular_systems_give_no_increment(A, b, inliers):
    s = solve_constrained(A, b, inliers, 0.003)
    assert s.x is None and s.condition_number == float("inf") and s.weak_directions.shape == (6, 6)
    assert s.free_directions == 6


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="degeneracy_ratio"):
        solve_constrained(np.eye(6), np.ones(6), 100, 1.0)
    with pytest.raises(ValueError, match="weak_ratio"):
        solve_constrained(np.eye(6), np.ones(6), 100, 0.0, -0.1)
    with pytest.raises(ValueError, match=r"\(6, 6\)"):
        solve_constrained(np.eye(5), np.ones(5), 100, 0.003)
