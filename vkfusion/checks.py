"""Argument checks shared by the Python stage wrappers (ValueError naming the argument)."""
from __future__ import annotations

import math


def check_positive(name: str, value: float) -> float:
    """float(value) when it is finite and > 0, else ValueError naming `name`."""
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v
