"""Rigid-transform checks and helpers shared by the API boundary, loaders and evaluation."""
from __future__ import annotations

import numpy as np


def check_rigid(name: str, T: np.ndarray, tol: float = 1e-4) -> np.ndarray:
    """Return `T` as a (4, 4) float64 array, or raise ValueError naming `name`.

    A rigid transform has a finite rotation block with R^T R = I and det R = +1 (within `tol`)
    and a last row of (0, 0, 0, 1).
    """
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} must be finite, got {T.tolist()}")
    R = T[:3, :3]
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=tol):
        raise ValueError(f"{name} last row must be (0, 0, 0, 1), got {T[3].tolist()}")
    if not np.allclose(R.T @ R, np.eye(3), atol=tol) or np.linalg.det(R) < 0.0:
        raise ValueError(f"{name} rotation block is not a proper rotation (R^T R != I or det < 0)")
    return T


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid (4, 4) transform."""
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector `w` (radians), Rodrigues' formula."""
    w = np.asarray(w, dtype=np.float64)
    theta = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-12:
        return np.eye(3) + K
    K /= theta
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """Nearest proper rotation to `R` (SVD projection)."""
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def exp_se3(x: np.ndarray) -> np.ndarray:
    """(4, 4) exact SE(3) exponential of the twist x = (w, v): R = exp_so3(w), t = V(w) v."""
    x = np.asarray(x, np.float64)
    w, v = x[:3], x[3:]
    theta = float(np.linalg.norm(w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-8:
        V = np.eye(3) + 0.5 * K
    else:
        V = np.eye(3) + (1.0 - np.cos(theta)) / theta**2 * K + (theta - np.sin(theta)) / theta**3 * (K @ K)
    T = np.eye(4)
    T[:3, :3] = exp_so3(w)
    T[:3, 3] = V @ v
    return T
