"""Sparse features: pose estimation's second signal beside dense ICP, for its start and its check.

ORB keypoints on the colour image (OpenCV), lifted to 3-D with the registered depth, are matched
to the last tracked frame's (Hamming distance, Lowe's ratio test); a RANSAC PnP fit of the
reference's 3-D points to the live keypoints (OpenCV `solvePnPRansac`, refined on its inliers
with their live depth, `refine`) gives the live camera's pose. Where the motion prior misses (a
fast turn the projective association of ICP cannot bridge), ICP starts from it; where ICP and it
disagree, the frame is not tracked (vkfusion.tracking.tracker). BundleFusion (SIFT, Kabsch under
RANSAC) and ORB-SLAM2 (ORB, PnP) align features this way before or instead of dense alignment.

Pixels are normalised with the intrinsics before the fit (K = I), so a negative focal length
(ICL-NUIM's fy) needs nothing special.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..camera import Intrinsics
from ..config import FeatureConfig
from ..frame import Frame
from ..se3 import exp_se3

EDGE_SPREAD = 0.03  # a keypoint whose 3x3 depth spreads over this share of its depth sits on an edge: no 3-D point


@dataclass(frozen=True)
class FrameFeatures:
    """One frame's keypoints: pixels (N, 2) float32 positions in pixels; descriptors (N, 32) uint8
    ORB; points_cam (N, 3) float64 camera-frame metres, NaN where the depth gives no point (no
    measurement, outside the depth range, or a depth edge within a pixel); ms: host milliseconds
    of their detection."""

    pixels: np.ndarray
    descriptors: np.ndarray
    points_cam: np.ndarray
    ms: float = 0.0

    def __len__(self) -> int:
        return len(self.pixels)


@dataclass(frozen=True)
class FeaturePose:
    """A feature fit: T_world_cam (4, 4) float64 live camera pose; matches: ratio-test matches
    with a 3-D reference point; inliers: those RANSAC kept; ms: host milliseconds of the fit."""

    T_world_cam: np.ndarray
    matches: int
    inliers: int
    ms: float = 0.0


def depth_at(frame: Frame, u: np.ndarray, v: np.ndarray, depth_range_m: tuple[float, float]) -> np.ndarray:
    """(N,) float64 metres of the frame's depth at integer pixels (u, v), 0 where invalid or outside
    depth_range_m; reads the 16-bit image when the frame has one (no full conversion)."""
    lo, hi = depth_range_m
    if frame.depth_raw is not None:
        raw = frame.depth_raw[v, u]
        z = raw.astype(np.float64) / frame.depth_scale
        r_lo, r_hi = frame.raw_valid_range_m()
        lo, hi = max(lo, r_lo), min(hi, r_hi)
        z[(raw == 0) | (raw > frame.depth_raw_max)] = 0.0
    else:
        z = frame.depth_m[v, u].astype(np.float64)
        z[~np.isfinite(z)] = 0.0
    z[(z < lo) | (z > hi)] = 0.0
    return z


def depth_sigma_m(z: np.ndarray) -> np.ndarray:
    """Axial noise (m) of a structured-light depth at z metres (Nguyen et al. 2012, as ICP's weights)."""
    return 0.0012 + 0.0019 * np.maximum(z - 0.4, 0.0) ** 2


def refine(T_cam_reference: np.ndarray, points: np.ndarray, normalised: np.ndarray, live_z: np.ndarray,
           focal_px: float, iterations: int = 5, huber: float = 2.0) -> np.ndarray:
    """Gauss-Newton refinement of a PnP pose (4, 4), reference -> live camera, on matched
    reference points (N, 3) m, live normalised pixels (N, 2) and live depths (N,) m (NaN: none):
    reprojection residuals in pixels and, where the live pixel has depth, the depth residual in
    units of the two depths' noise (`depth_sigma_m`), so the depth fixes what reprojection leaves
    loose (the distance along the view), each point Huber-weighted at `huber` units."""
    T = T_cam_reference.copy()
    has_z = np.isfinite(live_z)
    z_live = np.where(has_z, live_z, 1.0)
    sigma_z = np.hypot(depth_sigma_m(points[:, 2]), depth_sigma_m(z_live))
    for _ in range(iterations):
        P = points @ T[:3, :3].T + T[:3, 3]
        z = np.maximum(P[:, 2], 1e-6)
        r = np.stack([focal_px * (P[:, 0] / z - normalised[:, 0]), focal_px * (P[:, 1] / z - normalised[:, 1]),
                      np.where(has_z, (P[:, 2] - z_live) / sigma_z, 0.0)], axis=1)
        dr_dP = np.zeros((len(P), 3, 3))
        dr_dP[:, 0, 0] = dr_dP[:, 1, 1] = focal_px / z
        dr_dP[:, 0, 2] = -focal_px * P[:, 0] / z ** 2
        dr_dP[:, 1, 2] = -focal_px * P[:, 1] / z ** 2
        dr_dP[:, 2, 2] = np.where(has_z, 1.0 / sigma_z, 0.0)
        dP = np.zeros((len(P), 3, 6))  # P' = exp(d) P: dP/d(w, v) = [-[P]x, I]
        dP[:, 0, 1], dP[:, 0, 2], dP[:, 1, 0] = P[:, 2], -P[:, 1], -P[:, 2]
        dP[:, 1, 2], dP[:, 2, 0], dP[:, 2, 1] = P[:, 0], P[:, 1], -P[:, 0]
        dP[:, :, 3:] = np.eye(3)
        J = dr_dP @ dP
        norm = np.linalg.norm(r, axis=1)
        w = np.where(norm <= huber, 1.0, huber / np.maximum(norm, 1e-12))
        A = np.einsum("n,nki,nkj->ij", w, J, J)
        b = np.einsum("n,nki,nk->i", w, J, r)
        try:
            x = -np.linalg.solve(A, b)
        except np.linalg.LinAlgError:
            break
        T = exp_se3(x) @ T
        if np.linalg.norm(x) < 1e-7:
            break
    return T


class FeatureMatcher:
    """ORB detection, matching and the PnP fit for one camera.

    intrinsics: the depth camera (colour registered to it); config: FeatureConfig;
    depth_range_m: (min, max) metres of depth that lifts keypoints (FusionConfig's range).
    """

    def __init__(self, intrinsics: Intrinsics, config: FeatureConfig, depth_range_m: tuple[float, float]) -> None:
        import cv2

        self._cv2 = cv2
        self.intrinsics = intrinsics
        self.config = config
        self.depth_range_m = (float(depth_range_m[0]), float(depth_range_m[1]))
        self._orb = cv2.ORB_create(nfeatures=config.max_features)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    def detect(self, color: np.ndarray, frame: Frame) -> FrameFeatures:
        """Keypoints of an (H, W, 3) uint8 RGB image registered to frame's depth."""
        start = time.perf_counter()
        cv2, k = self._cv2, self.intrinsics
        gray = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY)
        keypoints, descriptors = self._orb.detectAndCompute(gray, None)
        if descriptors is None or not keypoints:
            return FrameFeatures(np.zeros((0, 2), np.float32), np.zeros((0, 32), np.uint8), np.zeros((0, 3)),
                                 1000.0 * (time.perf_counter() - start))
        pixels = np.array([p.pt for p in keypoints], np.float32)
        u = np.clip(np.rint(pixels[:, 0]).astype(np.intp), 1, k.width - 2)
        v = np.clip(np.rint(pixels[:, 1]).astype(np.intp), 1, k.height - 2)
        window = np.stack([depth_at(frame, u + du, v + dv, self.depth_range_m)
                           for dv in (-1, 0, 1) for du in (-1, 0, 1)], axis=1)
        z = window[:, 4]
        lo, hi = window.min(axis=1), window.max(axis=1)
        ok = (lo > 0.0) & (hi - lo <= EDGE_SPREAD * z)
        x = (pixels[:, 0] - k.cx) / k.fx
        y = (pixels[:, 1] - k.cy) / k.fy
        points = np.stack([x * z, y * z, z], axis=1)
        points[~ok] = np.nan
        return FrameFeatures(pixels, descriptors, points, 1000.0 * (time.perf_counter() - start))

    def pose(self, live: FrameFeatures, reference: FrameFeatures, T_world_reference: np.ndarray) -> Optional[FeaturePose]:
        """The live camera's pose from matches of its keypoints to the reference's 3-D points (the
        reference seen from T_world_reference); None with fewer than config.min_inliers matches
        or RANSAC inliers."""
        start = time.perf_counter()
        cv2, c, k = self._cv2, self.config, self.intrinsics
        if len(live) < c.min_inliers or len(reference) < c.min_inliers:
            return None
        pairs = self._matcher.knnMatch(reference.descriptors, live.descriptors, k=2)
        ref_i, live_i = [], []
        for p in pairs:
            if len(p) == 2 and p[0].distance < c.match_ratio * p[1].distance:
                ref_i.append(p[0].queryIdx)
                live_i.append(p[0].trainIdx)
        ref_i, live_i = np.asarray(ref_i, np.intp), np.asarray(live_i, np.intp)
        has_point = np.isfinite(reference.points_cam[ref_i, 0]) if len(ref_i) else np.zeros(0, bool)
        ref_i, live_i = ref_i[has_point], live_i[has_point]
        if len(ref_i) < c.min_inliers:
            return None
        points = reference.points_cam[ref_i]
        px = live.pixels[live_i].astype(np.float64)
        normalised = np.stack([(px[:, 0] - k.cx) / k.fx, (px[:, 1] - k.cy) / k.fy], axis=1)
        K, tol = np.eye(3), c.ransac_reprojection_px / abs(k.fx)
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(points, normalised, K, None, iterationsCount=c.ransac_iterations,
                                                     reprojectionError=tol, confidence=0.999,
                                                     flags=cv2.SOLVEPNP_AP3P)
        if not ok or inliers is None or len(inliers) < c.min_inliers:
            return None
        inliers = inliers.ravel()
        T_cam_reference = np.eye(4)
        T_cam_reference[:3, :3] = cv2.Rodrigues(rvec)[0]
        T_cam_reference[:3, 3] = tvec.ravel()
        T_cam_reference = refine(T_cam_reference, points[inliers], normalised[inliers],
                                 live.points_cam[live_i[inliers], 2], abs(k.fx))
        T = T_world_reference @ np.linalg.inv(T_cam_reference)
        if not np.all(np.isfinite(T)):
            return None
        return FeaturePose(T, len(ref_i), len(inliers), 1000.0 * (time.perf_counter() - start))
