"""Colour that changes with the camera: a light carried with it, and auto-exposure.

The renderer gives unlit albedo (vkfusion.synthetic.render); these turn it into what a camera with
a headlamp or a phone's torch records, and what an auto-exposing camera does to it, so the
photometric term of tracking can be tried where colour disagrees with geometry.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraLight:
    """A point light at the camera centre: a surface point's brightness is
    ambient + (1 - ambient) * cos(incidence) * (reference_m / distance)^2 times its albedo,
    distance the point's distance from the camera, clipped to 255: the same wall brightens as the
    camera comes near and darkens where it is seen obliquely."""

    ambient: float = 0.25
    reference_m: float = 1.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.ambient <= 1.0 or not self.reference_m > 0.0:
            raise ValueError(f"CameraLight needs 0 <= ambient <= 1 and reference_m > 0, got {self}")

    def shading(self, distance_m: np.ndarray, cos_incidence: np.ndarray) -> np.ndarray:
        """(H, W) brightness factor of points at distance_m (H, W) metres seen at cos_incidence (H, W)."""
        d = np.maximum(np.asarray(distance_m, np.float64), 1e-3)
        return self.ambient + (1.0 - self.ambient) * np.asarray(cos_incidence, np.float64) * (self.reference_m / d) ** 2


@dataclass(frozen=True)
class ExposureChange:
    """Auto-exposure stepping: from frame `start` over `frames` frames the recorded colour goes
    smoothly from gain 1, bias 0 to `gain`, `bias` (bias in 0..255 units), and stays there."""

    start: int
    frames: int = 5
    gain: float = 0.6
    bias: float = 20.0

    def __post_init__(self) -> None:
        if self.start < 0 or self.frames < 1 or not self.gain > 0.0:
            raise ValueError(f"ExposureChange needs start >= 0, frames >= 1 and gain > 0, got {self}")

    def gain_bias(self, index: int) -> tuple[float, float]:
        """(gain, bias) of frame `index`."""
        s = float(np.clip((index - self.start) / self.frames, 0.0, 1.0))
        s = s * s * (3.0 - 2.0 * s)
        return 1.0 + (self.gain - 1.0) * s, self.bias * s


def apply(color: np.ndarray, shading=None, gain: float = 1.0, bias: float = 0.0) -> np.ndarray:
    """(H, W, 3) uint8 albedo times shading ((H, W) or None), then gain and bias, clipped to 0..255."""
    c = color.astype(np.float64)
    if shading is not None:
        c = c * shading[..., None]
    return np.clip(np.rint(c * gain + bias), 0, 255).astype(np.uint8)
