"""A pose graph of keyframes, optimised with GTSAM (Dellaert et al., gtsam.org; PyPI `gtsam`).

Nodes are keyframe poses T_world_cam; odometry edges join consecutive keyframes with the motion
tracking measured between them, loop edges join a keyframe to an earlier one it was matched
against. Each edge's information matrix comes from ICP: `icp_information` turns the normal
matrix J^T J of the point-to-plane system (vkfusion.icp: the increment is taken in the world
frame about the model camera centre) into the information of GTSAM's body-frame Pose3 tangent,
divided by the residual variance. The first keyframe is held fixed (it is the world frame).
Levenberg-Marquardt moves the poses; `optimise` returns them all.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

__all__ = ["PoseGraph", "icp_information", "information_of"]

INFORMATION_FLOOR = 1e-6  # share of the largest eigenvalue below which information is clamped (positive definite)


def icp_information(A: np.ndarray, rms_residual_m: float, T_world_cam: np.ndarray, centre_w: np.ndarray) -> np.ndarray:
    """(6, 6) information of a pose T_world_cam in GTSAM's tangent (body frame, rotation first)
    from ICP's normal matrix A (the twist about centre_w in the world frame, rad and m) and its
    RMS residual in metres: Ad^T A Ad / rms^2 with Ad the adjoint taking the body twist to ICP's,
    eigenvalues clamped to INFORMATION_FLOOR of the largest (a direction ICP did not constrain
    keeps almost no information, so a loop's correction goes there)."""
    import gtsam

    shift = np.eye(4)
    shift[:3, 3] = -np.asarray(centre_w, np.float64)
    # T exp(xi) = Tr(c) exp(x) Tr(-c) T  =>  x = Ad(Tr(-c) T) xi
    Ad = gtsam.Pose3(shift @ np.asarray(T_world_cam, np.float64)).AdjointMap()
    info = Ad.T @ np.asarray(A, np.float64) @ Ad / max(rms_residual_m, 1e-4) ** 2
    info = 0.5 * (info + info.T)
    w, V = np.linalg.eigh(info)
    w = np.maximum(w, INFORMATION_FLOOR * max(w[-1], 1e-12))
    return (V * w) @ V.T


def information_of(icp) -> Optional[np.ndarray]:
    """`icp_information` of an IcpResult's last iteration (None without one or without inliers)."""
    if icp is None or not icp.inliers:
        return None
    return icp_information(icp.normal_matrix, icp.rms_residual_m, icp.T_world_cam, icp.centre_w)


class PoseGraph:
    """Keyframe poses and the edges between them."""

    def __init__(self) -> None:
        self.poses: list[np.ndarray] = []
        self._edges: list[tuple[int, int, np.ndarray, np.ndarray, bool]] = []

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def loops(self) -> int:
        return sum(1 for e in self._edges if e[4])

    def add_keyframe(self, T_world_cam: np.ndarray, information: Optional[np.ndarray] = None) -> int:
        """Adds a node at T_world_cam, joined to the previous one by an odometry edge with
        `information` (6, 6) (required after the first node); returns its index."""
        k = len(self.poses)
        self.poses.append(np.array(T_world_cam, np.float64))
        if k > 0:
            if information is None:
                raise ValueError("an odometry edge needs its information matrix")
            self._edges.append((k - 1, k, np.linalg.inv(self.poses[k - 1]) @ self.poses[k],
                                np.asarray(information, np.float64), False))
        return k

    def add_loop(self, i: int, j: int, T_i_j: np.ndarray, information: np.ndarray) -> None:
        """A loop edge: node j seen from node i at T_i_j ((4, 4), T_world_i^-1 T_world_j)."""
        if not (0 <= i < len(self.poses) and 0 <= j < len(self.poses)) or i == j:
            raise ValueError(f"a loop needs two different nodes of the {len(self.poses)}, got {i} and {j}")
        self._edges.append((i, j, np.asarray(T_i_j, np.float64), np.asarray(information, np.float64), True))

    def optimise(self, max_iterations: int = 100) -> list[np.ndarray]:
        """Optimises every node but the first (held fixed) and stores the result; returns the poses."""
        import gtsam

        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        graph.add(gtsam.NonlinearEqualityPose3(0, gtsam.Pose3(self.poses[0])))
        for k, T in enumerate(self.poses):
            values.insert(k, gtsam.Pose3(T))
        for i, j, T_ij, info, _ in self._edges:
            graph.add(gtsam.BetweenFactorPose3(i, j, gtsam.Pose3(T_ij), gtsam.noiseModel.Gaussian.Information(info)))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(max_iterations)
        result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
        self.poses = [result.atPose3(k).matrix() for k in range(len(self.poses))]
        return [T.copy() for T in self.poses]
