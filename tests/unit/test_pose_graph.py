"""The keyframe pose graph (vkfusion.tracking.pose_graph, GTSAM): a drifted loop is pulled back by
its loop edge, and ICP's information is carried into GTSAM's tangent."""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion.icp import apply_increment
from vkfusion.se3 import exp_se3
from vkfusion.tracking.pose_graph import PoseGraph, icp_information


def square_loop(n_side: int = 5, side_m: float = 2.0):
    """(true poses, drifted poses): a walk round a square, turning 90 degrees at the corners; the
    drifted walk turns 1 degree too many at every step."""
    true, drift = [np.eye(4)], [np.eye(4)]
    step = np.eye(4)
    step[0, 3] = side_m / n_side
    turn = exp_se3(np.array([0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0]))
    bias = exp_se3(np.array([0.0, 0.0, np.radians(1.0), 0.0, 0.0, 0.0]))
    for side in range(4):
        for i in range(n_side):
            s = step @ turn if i == n_side - 1 else step
            true.append(true[-1] @ s)
            drift.append(drift[-1] @ s @ bias)
    return true, drift


def test_a_loop_edge_pulls_a_drifted_loop_back():
    true, drift = square_loop()
    g = PoseGraph()
    info = np.diag([1e4] * 3 + [1e4] * 3)
    for T in drift[:-1]:
        g.add_keyframe(T, info if len(g) else None)
    # the walk ends where it began: a loop edge from node 0 to the last node, as true
    last = g.add_keyframe(drift[-1], info)
    assert np.linalg.norm(drift[-1][:3, 3] - true[-1][:3, 3]) > 0.3  # 20 degrees of drift: ~40 cm off
    g.add_loop(0, last, np.linalg.inv(true[0]) @ true[-1], info * 10)
    poses = g.optimise()
    assert np.array_equal(poses[0], np.eye(4))  # the world frame stays
    err = [np.linalg.norm(P[:3, 3] - T[:3, 3]) for P, T in zip(poses, true)]
    assert max(err) < 0.05, err  # the drift is spread over the 20 odometry edges
    assert g.loops == 1 and len(g) == 21


def test_weak_directions_take_the_correction():
    """Two nodes 1 m apart along x; odometry information is strong in every direction but x; a loop
    edge says the second node is 1.1 m away: the correction goes into x, nothing else moves."""
    g = PoseGraph()
    T1 = np.eye(4)
    T1[0, 3] = 1.0
    g.add_keyframe(np.eye(4))
    g.add_keyframe(T1, np.diag([1e6, 1e6, 1e6, 1e-2, 1e6, 1e6]))
    T_loop = np.eye(4)
    T_loop[:3, 3] = (1.1, 0.05, 0.0)
    g.add_loop(0, 1, T_loop, np.diag([1e2] * 6))
    P = g.optimise()[1]
    assert P[0, 3] == pytest.approx(1.1, abs=1e-3)
    assert abs(P[1, 3]) < 1e-3  # y is held by the odometry


def test_icp_information_is_the_normal_matrix_in_the_body_tangent():
    """A small body twist xi moves the pose as ICP's world twist x = Ad xi about the centre; the
    information must give the same quadratic form: xi^T I xi = x^T A x / rms^2."""
    rng = np.random.default_rng(0)
    M = rng.standard_normal((6, 6))
    A = M @ M.T + 6 * np.eye(6)
    T = exp_se3(rng.standard_normal(6) * 0.5)
    centre = rng.standard_normal(3)
    info = icp_information(A, 0.002, T, centre)
    for _ in range(3):
        xi = rng.standard_normal(6) * 1e-4
        T_new = T @ exp_se3(xi)
        # the world twist about the centre that moves T to T_new (first order)
        D = T_new @ np.linalg.inv(T)
        shift = np.eye(4)
        shift[:3, 3] = centre
        L = np.linalg.inv(shift) @ D @ shift  # = exp(x)
        x = np.array([L[2, 1], L[0, 2], L[1, 0], *L[:3, 3]])
        np.testing.assert_allclose(apply_increment(T, x, centre), T_new, atol=1e-7)
        assert xi @ info @ xi == pytest.approx(x @ A @ x / 0.002 ** 2, rel=1e-3)


def test_an_odometry_edge_needs_information_and_a_loop_two_nodes():
    g = PoseGraph()
    g.add_keyframe(np.eye(4))
    with pytest.raises(ValueError, match="information"):
        g.add_keyframe(np.eye(4))
    with pytest.raises(ValueError, match="two different nodes"):
        g.add_loop(0, 0, np.eye(4), np.eye(6))
