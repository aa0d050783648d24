"""Degeneracy-aware solve of the point-to-plane normal equations (vkfusion.icp).

After Gelfand et al., "Geometrically stable sampling for the ICP algorithm" (3DIM 2003), and
Zhang, Kaess and Singh, "On degeneracy of optimization-based state estimation problems" (ICRA
2016): the 6x6 system A x = -b is made unit-free by measuring rotations in metres at the length
scale L of the associated points, L = sqrt(trace(A_rot) / trace(A_trans)) (the RMS lever arm of
the correspondences about the rotation centre, each weighted by its normal's share across the
lever), then eigen-decomposed. Directions whose eigenvalue is below `degeneracy_ratio` times the
largest are not constrained by the geometry (a wall seen alone leaves its two in-plane
translations and the rotation about its normal; a corridor its long axis). The increment is
solved in the constrained directions only, so along the free ones the pose stays where the ICP
started: the motion prior. Directions below a larger `weak_ratio` are constrained, but weakly
enough that projective ICP may slide along them (measured: a walk along a wall 0.8 m away slid
17 cm at eigenvalue shares of 0.002-0.004; rooms stay above 0.003 on the last iteration); they are
reported, not held. Pure numpy: this is also the reference of the solve.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["ConstrainedSolve", "solve_constrained"]


@dataclass(frozen=True)
class ConstrainedSolve:
    """x: (6,) float64 increment (wx, wy, wz, tx, ty, tz) in rad and m, zero along the weak
    free directions; None when the system is singular (fewer than 6 inliers, non-finite, or no
    direction constrained at all). condition_number: largest over smallest eigenvalue of the
    unit-free system (inf when singular). weak_directions: (k, 6) float64 unit vectors of the
    unit-free system (rotation part in rad x length_scale_m, translation in m) whose eigenvalue is
    below weak_ratio times the largest, weakest first, k in 0..6 (all 6 when singular).
    free_directions: how many of those (the first) were below degeneracy_ratio and held.
    length_scale_m: L (NaN when singular)."""

    x: Optional[np.ndarray]
    condition_number: float
    weak_directions: np.ndarray
    free_directions: int
    length_scale_m: float


def _singular() -> ConstrainedSolve:
    return ConstrainedSolve(None, float("inf"), np.eye(6), 6, float("nan"))


def solve_constrained(A: np.ndarray, b: np.ndarray, inliers: int, degeneracy_ratio: float,
                      weak_ratio: float = 0.0) -> ConstrainedSolve:
    """Solve A x = -b (A: (6, 6) symmetric J^T J, b: (6,) J^T r, float64) in the directions the
    geometry constrains: eigenvalues of the unit-free system at least degeneracy_ratio (in [0, 1))
    times the largest. degeneracy_ratio 0 gives the full solve of a non-singular system. Directions
    below max(weak_ratio, degeneracy_ratio) times the largest are reported weak."""
    A = np.asarray(A, np.float64)
    b = np.asarray(b, np.float64)
    if A.shape != (6, 6) or b.shape != (6,):
        raise ValueError(f"A must be (6, 6) and b (6,), got {A.shape} and {b.shape}")
    for name, ratio in (("degeneracy_ratio", degeneracy_ratio), ("weak_ratio", weak_ratio)):
        if not 0.0 <= ratio < 1.0:
            raise ValueError(f"{name} must be in [0, 1), got {ratio!r}")
    if inliers < 6 or not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        return _singular()
    rot, trans = np.trace(A[:3, :3]), np.trace(A[3:, 3:])
    if not (rot > 0.0 and trans > 0.0):
        return _singular()
    L = float(np.sqrt(rot / trans))
    s = np.array([1.0 / L] * 3 + [1.0] * 3)
    eigval, eigvec = np.linalg.eigh(A * s[:, None] * s[None, :])
    top = eigval[-1]
    if not top > 0.0:
        return _singular()
    strong = eigval > max(degeneracy_ratio * top, 1e-12 * top)
    if not np.any(strong):
        return _singular()
    V = eigvec[:, strong]
    u = -V @ ((V.T @ (s * b)) / eigval[strong])
    cond = float(top / eigval[0]) if eigval[0] > 0.0 else float("inf")
    weak = eigval < max(weak_ratio, degeneracy_ratio) * top
    return ConstrainedSolve(s * u, cond, eigvec[:, weak | ~strong].T.copy(), int(np.sum(~strong)), L)
