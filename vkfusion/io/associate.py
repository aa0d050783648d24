"""Timestamp association (the rule of TUM RGB-D's associate.py / evaluate_ate.py)."""
from __future__ import annotations

from typing import List, Tuple

import numpy as np


def associate(t_a: np.ndarray, t_b: np.ndarray, max_difference: float = 0.02,
              offset_b: float = 0.0) -> List[Tuple[int, int]]:
    """Pairs (i, j) matching t_a[i] with t_b[j] + offset_b, sorted by i.

    Greedy: candidate pairs with |t_a[i] - t_b[j] - offset_b| < max_difference are taken in order
    of increasing difference, each index used at most once (TUM associate.py). t_b must be sorted.
    """
    t_a = np.asarray(t_a, dtype=np.float64)
    t_b = np.asarray(t_b, dtype=np.float64) + offset_b
    lo = np.searchsorted(t_b, t_a - max_difference, side="left")
    hi = np.searchsorted(t_b, t_a + max_difference, side="right")
    cand = [(abs(t_a[i] - t_b[j]), i, j) for i in range(len(t_a)) for j in range(lo[i], hi[i])
            if abs(t_a[i] - t_b[j]) < max_difference]
    cand.sort()
    used_a, used_b, pairs = set(), set(), []
    for _, i, j in cand:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            pairs.append((i, j))
    return sorted(pairs)
