"""References for the intensity kernels of ICP's photometric term (shaders/icp_intensity_*.comp).

Intensity images are (H, W) float32 in [0, 1] (band-passed ones about 0.5); reference maps
(H, W, 4) float32 (I, dI/du, dI/dv, 1), gradients in intensity per pixel.
"""
from __future__ import annotations

import numpy as np

GREY_WEIGHTS = (0.299, 0.587, 0.114)


def icp_intensity_convert(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W) float32 intensity (0.299 r + 0.587 g + 0.114 b) / 255."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.dtype} {rgb.shape}")
    return (rgb.astype(np.float64) / 255.0 @ np.array(GREY_WEIGHTS)).astype(np.float32)


def icp_intensity_downsample(intensity: np.ndarray) -> np.ndarray:
    """(H, W) -> (max(1, H // 2), max(1, W // 2)) float32: the mean of source pixels
    (2u..2u+1, 2v..2v+1), clamped to the source."""
    src = np.asarray(intensity, np.float64)
    h, w = src.shape
    dh, dw = max(1, h // 2), max(1, w // 2)
    out = np.zeros((dh, dw))
    for k in range(4):
        y = np.minimum(2 * np.arange(dh) + k // 2, h - 1)[:, None]
        x = np.minimum(2 * np.arange(dw) + k % 2, w - 1)[None, :]
        out += src[y, x]
    return (0.25 * out).astype(np.float32)


def icp_intensity_pyramid(intensity: np.ndarray, levels: int) -> list[np.ndarray]:
    """[level 0, ..., level levels - 1] by icp_intensity_downsample."""
    out = [np.asarray(intensity, np.float32)]
    for _ in range(1, levels):
        out.append(icp_intensity_downsample(out[-1]))
    return out


def icp_intensity_band(intensity: np.ndarray, coarse: np.ndarray, shift: int) -> np.ndarray:
    """(H, W) float32: intensity minus the coarse band level (`shift` levels coarser, (CH, CW))
    sampled bilinearly at each pixel's centre ((x + 0.5) / 2^shift - 0.5, clamped to the coarse
    image), plus 0.5."""
    src, low = np.asarray(intensity, np.float64), np.asarray(coarse, np.float64)
    h, w = src.shape
    ch, cw = low.shape
    s = float(1 << shift)
    x = np.clip((np.arange(w) + 0.5) / s - 0.5, 0.0, cw - 1.0)
    y = np.clip((np.arange(h) + 0.5) / s - 0.5, 0.0, ch - 1.0)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    x1, y1 = np.minimum(x0 + 1, cw - 1), np.minimum(y0 + 1, ch - 1)
    fx, fy = (x - x0)[None, :], (y - y0)[:, None]
    top = low[y0][:, x0] * (1 - fx) + low[y0][:, x1] * fx
    bottom = low[y1][:, x0] * (1 - fx) + low[y1][:, x1] * fx
    return (src - (top * (1 - fy) + bottom * fy) + 0.5).astype(np.float32)


def icp_intensity_bands(intensity: np.ndarray, levels: int, band_shift: int) -> list[np.ndarray]:
    """Band-passed intensity of levels 0..levels-1 of a level-0 intensity image: each level of the
    pyramid (icp_intensity_pyramid) minus the one band_shift levels coarser (icp_intensity_band)."""
    pyramid = icp_intensity_pyramid(intensity, levels + band_shift)
    return [icp_intensity_band(pyramid[l], pyramid[l + band_shift], band_shift) for l in range(levels)]


def icp_intensity_gradient(intensity: np.ndarray) -> np.ndarray:
    """(H, W) -> (H, W, 4) float32 (I, dI/du, dI/dv, 1): central differences, one-sided at the
    border, 0 across a 1-pixel-wide image."""
    src = np.asarray(intensity, np.float64)
    h, w = src.shape
    out = np.zeros((h, w, 4))
    out[..., 0] = src
    for axis, n in ((1, w), (0, h)):
        i = np.arange(n)
        lo, hi = np.maximum(i - 1, 0), np.minimum(i + 1, n - 1)
        span = np.maximum(hi - lo, 1)
        diff = (np.take(src, hi, axis) - np.take(src, lo, axis))
        out[..., 2 - axis] = diff / (span[None, :] if axis == 1 else span[:, None])
    out[..., 3] = 1.0
    return out.astype(np.float32)
