"""Host side of ICP (vkfusion.icp): term unpacking, the 6x6 solve, the SE(3) update."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from vkfusion.icp import NormalEquations, apply_increment, solve_increment, unpack_terms
from vkfusion.se3 import exp_se3
from vkfusion.se3 import check_rigid, exp_so3


def _system(x_true: np.ndarray, centre: np.ndarray, seed: int = 0):
    """Normal equations of points on random planes moved by Tr(c) exp(x_true) Tr(-c)."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(-1.0, 1.0, (500, 3)) + centre + (0.0, 0.0, 2.0)
    n = rng.standard_normal((500, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    T = apply_increment(np.eye(4), x_true, centre)
    v_model = v @ T[:3, :3].T + T[:3, 3]
    n_model = n @ T[:3, :3].T
    r = np.sum(n_model * (v - v_model), axis=1)
    J = np.concatenate([np.cross(v - centre, n_model), n_model], axis=1)
    return NormalEquations(J.T @ J, J.T @ r, float(r @ r), 500, 500), v, v_model


def test_unpack_terms_builds_symmetric_system():
    terms = np.arange(32, dtype=np.float32)
    eq = unpack_terms(terms)
    assert np.array_equal(eq.A, eq.A.T)
    assert eq.A[0, 0] == 0 and eq.A[0, 5] == 5 and eq.A[1, 1] == 6 and eq.A[5, 5] == 20 and eq.A[3, 1] == 8
    np.testing.assert_array_equal(eq.b, np.arange(21, 27))
    assert (eq.sum_r2, eq.inliers, eq.valid_live) == (27.0, 28, 29)
    assert (eq.photometric_r2, eq.photometric_pixels) == (30.0, 31)
    with pytest.raises(ValueError, match="terms must have shape"):
        unpack_terms(np.zeros(30))


@pytest.mark.parametrize("centre", [(0.0, 0.0, 0.0), (1.5, -2.0, 3.0)])
def test_solve_recovers_small_increment_about_centre(centre):
    centre = np.array(centre)
    x_true = np.array([0.002, -0.001, 0.0015, 0.003, -0.002, 0.001])
    eq, v, v_model = _system(x_true, centre)
    solve = solve_increment(eq, 0.003)
    x, cond = solve.x, solve.condition_number
    assert cond < 1e3 and len(solve.weak_directions) == 0
    np.testing.assert_allclose(x, x_true, rtol=0, atol=1e-5)  # first-order model, |x| ~ 3e-3
    T = apply_increment(np.eye(4), x, centre)
    assert np.max(np.abs(v @ T[:3, :3].T + T[:3, 3] - v_model)) < 1e-4  # metres


def test_gauss_newton_iterates_to_exact_motion():
    centre = np.array([0.5, 0.2, -0.3])
    x_true = np.array([0.05, -0.03, 0.04, 0.04, -0.02, 0.03])  # ~4 degrees, ~5 cm
    _, v, v_model = _system(x_true, centre, seed=1)
    rng = np.random.default_rng(1)
    n = rng.standard_normal((500, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    T_target = apply_increment(np.eye(4), x_true, centre)
    n_model = n @ T_target[:3, :3].T
    T = np.eye(4)
    for _ in range(6):
        v_w = v @ T[:3, :3].T + T[:3, 3]
        r = np.sum(n_model * (v_w - v_model), axis=1)
        J = np.concatenate([np.cross(v_w - centre, n_model), n_model], axis=1)
        x = solve_increment(NormalEquations(J.T @ J, J.T @ r, float(r @ r), 500, 500), 0.003).x
        T = apply_increment(T, x, centre)
    np.testing.assert_allclose(T, T_target, rtol=0, atol=1e-9)
    check_rigid("T", T, tol=1e-12)


def test_singular_systems_give_no_step():
    good, _, _ = _system(np.full(6, 1e-3), np.zeros(3))
    few = NormalEquations(good.A, good.b, 0.0, 5, 500)
    assert solve_increment(few, 0.003).x is None
    nan_b = NormalEquations(good.A, np.full(6, np.nan), 0.0, 500, 500)
    assert solve_increment(nan_b, 0.003).x is None
    inf_a = NormalEquations(np.full((6, 6), np.inf), good.b, 0.0, 500, 500)
    assert solve_increment(inf_a, 0.003).x is None


def test_exp_se3_matches_matrix_exponential():
    rng = np.random.default_rng(4)
    for scale in (1e-10, 1e-3, 0.5, 2.0):
        x = rng.standard_normal(6) * scale
        twist = np.zeros((4, 4))
        twist[:3, :3] = [[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]]
        twist[:3, 3] = x[3:]
        np.testing.assert_allclose(exp_se3(x), scipy.linalg.expm(twist), rtol=0, atol=1e-12)


def test_apply_increment_rotates_about_centre_and_stays_rigid():
    centre = np.array([1.0, 2.0, 3.0])
    T_est = np.eye(4)
    T_est[:3, :3] = exp_so3([0.1, 0.2, 0.3])
    T_est[:3, 3] = (0.5, 0.0, -1.0)
    T = apply_increment(np.eye(4), np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0]), centre)
    np.testing.assert_allclose(T[:3, :3] @ centre + T[:3, 3], centre, atol=1e-12)  # the centre is fixed
    T2 = apply_increment(T_est, np.array([0.01, 0.02, -0.03, 0.1, 0.2, 0.3]), centre)
    check_rigid("T2", T2, tol=1e-12)
