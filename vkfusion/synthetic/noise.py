"""Kinect v1-like depth noise (Nguyen, Izadi and Lovell, 3DIMPVT 2012), every effect switchable.

Applied to a clean depth image in this order: lateral pixel shift, axial Gaussian noise,
disparity quantisation, grazing-angle dropout, random missing pixels, range limits. Invalid
output pixels are 0. Each effect draws from its own generator spawned from the caller's, so
switching one effect off leaves the others' random draws unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Intrinsics

_N_STREAMS = 4


@dataclass(frozen=True)
class NoiseModel:
    """Depth sensor noise parameters (metres, degrees, pixels at `native_width_px`).

    axial: add Gaussian depth noise sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2
        [+ 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2 if angle_term], theta clamped to
        max_angle_deg; theta is the angle between surface normal and viewing ray.
    lateral: resample each pixel from a neighbour offset by round(N(0, sigma_L)) pixels per
        axis, sigma_L = (0.8 + 0.035 theta / (pi/2 - theta)) * width / native_width_px.
    quantize: Kinect v1 disparity quantisation, z = b f / (round(s b f / z) / s) with
        b = baseline_m, s = subpixel and f = fx * native_width_px / width (the sensor's native
        focal length, so a downsampled image keeps VGA quantisation).
    grazing_dropout: pixels with theta > grazing_angle_deg are dropped with grazing_drop_prob.
    missing_fraction: fraction of pixels dropped uniformly at random (0 disables).
    depth_min_m, depth_max_m: measured depths outside [min, max] become 0.
    """

    axial: bool = True
    angle_term: bool = True
    lateral: bool = True
    quantize: bool = True
    grazing_dropout: bool = True
    missing_fraction: float = 0.01
    depth_min_m: float = 0.4
    depth_max_m: float = 4.5
    baseline_m: float = 0.075
    subpixel: int = 8
    native_width_px: int = 640
    grazing_angle_deg: float = 78.0
    grazing_drop_prob: float = 0.9
    max_angle_deg: float = 80.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.missing_fraction <= 1.0:
            raise ValueError(f"missing_fraction must be in [0, 1], got {self.missing_fraction}")
        if not 0.0 <= self.grazing_drop_prob <= 1.0:
            raise ValueError(f"grazing_drop_prob must be in [0, 1], got {self.grazing_drop_prob}")
        if not 0.0 <= self.depth_min_m < self.depth_max_m:
            raise ValueError(f"need 0 <= depth_min_m < depth_max_m, got {self.depth_min_m}, {self.depth_max_m}")
        if self.baseline_m <= 0.0 or self.subpixel < 1 or self.native_width_px < 1:
            raise ValueError("baseline_m, subpixel and native_width_px must be positive")
        if not 0.0 < self.max_angle_deg < 90.0:
            raise ValueError(f"max_angle_deg must be in (0, 90), got {self.max_angle_deg}")

    def _theta(self, theta_rad) -> np.ndarray:
        return np.minimum(np.asarray(theta_rad, dtype=np.float64), np.deg2rad(self.max_angle_deg))

    def sigma_axial_m(self, depth_m, theta_rad=0.0) -> np.ndarray:
        """Axial standard deviation in metres at depth_m and incidence theta_rad (broadcast)."""
        z = np.asarray(depth_m, dtype=np.float64)
        sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
        if self.angle_term:
            th = self._theta(theta_rad)
            sigma = sigma + 0.0001 / np.sqrt(np.maximum(z, 1e-6)) * th**2 / (np.pi / 2 - th) ** 2
        return sigma

    def sigma_lateral_px(self, theta_rad, width: int) -> np.ndarray:
        """Lateral standard deviation in pixels of an image `width` pixels wide."""
        th = self._theta(theta_rad)
        return (0.8 + 0.035 * th / (np.pi / 2 - th)) * width / self.native_width_px

    def disparity_focal_px(self, intrinsics: Intrinsics) -> float:
        """Focal length (pixels) of the native-resolution sensor used for quantisation."""
        return abs(intrinsics.fx) * self.native_width_px / intrinsics.width

    def quantize_depth(self, depth_m: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """Depth after disparity quantisation (float64); values <= 0 stay 0."""
        z = np.asarray(depth_m, dtype=np.float64)
        bf = self.baseline_m * self.disparity_focal_px(intrinsics)
        units = np.round(self.subpixel * bf / np.where(z > 0.0, z, np.inf))
        return np.where(units > 0.0, self.subpixel * bf / np.maximum(units, 1.0), 0.0)

    def apply(self, depth_m: np.ndarray, cos_incidence: np.ndarray, intrinsics: Intrinsics,
              rng: np.random.Generator) -> np.ndarray:
        """Noisy (H, W) float32 depth in metres, 0 = invalid, from clean depth (H, W) (0 = invalid).

        cos_incidence: (H, W) |cos| of the angle between surface normal and viewing ray.
        """
        intrinsics.check_image("depth_m", depth_m)
        streams = [np.random.default_rng(s) for s in rng.integers(0, 2**63, size=_N_STREAMS)]
        z = np.asarray(depth_m, dtype=np.float64)
        theta = np.arccos(np.clip(np.asarray(cos_incidence, dtype=np.float64), 0.0, 1.0))
        if self.lateral:
            z, theta = _shift(z, theta, self.sigma_lateral_px(theta, intrinsics.width), streams[0])
        valid = np.isfinite(z) & (z > 0.0)
        z = np.where(valid, z, 0.0)
        if self.axial:
            z = z + self.sigma_axial_m(z, theta) * streams[1].standard_normal(z.shape)
        if self.quantize:
            z = self.quantize_depth(np.where(valid, z, 0.0), intrinsics)
        drop = ~valid
        if self.grazing_dropout:
            grazing = theta > np.deg2rad(self.grazing_angle_deg)
            drop |= grazing & (streams[2].random(z.shape) < self.grazing_drop_prob)
        if self.missing_fraction > 0.0:
            drop |= streams[3].random(z.shape) < self.missing_fraction
        drop |= (z < self.depth_min_m) | (z > self.depth_max_m)
        return np.where(drop, 0.0, z).astype(np.float32)


def _shift(z: np.ndarray, theta: np.ndarray, sigma_px: np.ndarray, rng: np.random.Generator):
    """Resample z and theta at per-pixel offsets round(N(0, sigma_px)), clamped to the image."""
    h, w = z.shape
    dv = np.rint(rng.standard_normal(z.shape) * sigma_px).astype(np.intp)
    du = np.rint(rng.standard_normal(z.shape) * sigma_px).astype(np.intp)
    v = np.clip(np.arange(h)[:, None] + dv, 0, h - 1)
    u = np.clip(np.arange(w)[None, :] + du, 0, w - 1)
    return z[v, u], theta[v, u]
