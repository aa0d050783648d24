"""Reference for the engine's self-test kernel (shaders/engine_saxpy.comp)."""
import numpy as np


def saxpy(a: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """a * x + y in float32; x, y: (n,) float32."""
    return (np.float32(a) * x.astype(np.float32) + y.astype(np.float32)).astype(np.float32)
