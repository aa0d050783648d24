"""Prediction coverage: how much of a depth frame the model predicts right after fusing it.

After integrating one frame, a raycast from the same pose should return a surface for nearly every
valid depth pixel; ICP has nothing to hold on to where the prediction is empty. Pixels at depth
edges are left out of the count (the model's silhouette there depends on the voxel size), isolated
missing pixels are not edges.
"""
from __future__ import annotations

import numpy as np

EDGE_RADIUS_PX = 2  # a pixel within this many pixels of a depth edge or the image border is left out
EDGE_JUMP_M = 0.05  # neighbouring valid depths differing by more than max(this, EDGE_JUMP_FRACTION * depth)
EDGE_JUMP_FRACTION = 0.05


def away_from_edges(depth_m: np.ndarray, radius_px: int = EDGE_RADIUS_PX) -> np.ndarray:
    """(H, W) bool: valid pixels (depth > 0) with no valid pixel within radius_px (square window)
    whose depth differs by more than max(EDGE_JUMP_M, EDGE_JUMP_FRACTION * depth), and at least
    radius_px from the image border. Invalid neighbours do not make an edge."""
    d = np.asarray(depth_m, np.float64)
    H, W = d.shape
    valid = d > 0
    ok = valid.copy()
    r = int(radius_px)
    if r > 0:
        ok[:r, :] = ok[-r:, :] = False
        ok[:, :r] = ok[:, -r:] = False
    centre = np.where(valid, d, np.nan)
    padded = np.pad(centre, r, constant_values=np.nan)
    limit = np.maximum(EDGE_JUMP_M, EDGE_JUMP_FRACTION * centre)
    with np.errstate(invalid="ignore"):
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                n = padded[r + dy:r + dy + H, r + dx:r + dx + W]
                ok &= ~(np.isfinite(n) & (np.abs(n - centre) > limit))
    return ok


def prediction_coverage(depth_m: np.ndarray, predicted_depth_m: np.ndarray) -> float:
    """Share of depth_m's valid pixels away from depth edges (`away_from_edges`) where
    predicted_depth_m ((H, W) metres, 0 = no surface, e.g. the raycast's depth) has a surface;
    NaN when there is no such pixel."""
    depth_m, predicted_depth_m = np.asarray(depth_m), np.asarray(predicted_depth_m)
    if depth_m.shape != predicted_depth_m.shape:
        raise ValueError(f"depth_m {depth_m.shape} and predicted_depth_m {predicted_depth_m.shape} differ in shape")
    counted = away_from_edges(depth_m)
    if not counted.any():
        return float("nan")
    return float((predicted_depth_m[counted] > 0).mean())
