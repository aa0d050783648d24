"""vkfusion: KinectFusion on Vulkan compute shaders.

The pure-Python parts (loaders, I/O, evaluation) import without Vulkan; names that need the
native engine are loaded on first use.
"""
from __future__ import annotations

from importlib import import_module
from typing import Any

from .camera import Intrinsics
from .frame import Frame

__version__ = "0.1.0"

_LAZY = {
    "VulkanError": ("vkfusion._native", "VulkanError"),
    "devices": ("vkfusion.engine", "devices"),
    "validation_messages": ("vkfusion.engine", "validation_messages"),
    "clear_validation_messages": ("vkfusion.engine", "clear_validation_messages"),
    "default_context": ("vkfusion.engine", "default_context"),
    "Context": ("vkfusion.engine", "Context"),
    "TSDFVolume": ("vkfusion.maps", "TSDFVolume"),
    "SparseTSDFVolume": ("vkfusion.maps", "SparseTSDFVolume"),
    "SurfaceMeasurement": ("vkfusion.surface_measurement", "SurfaceMeasurement"),
    "KinectFusion": ("vkfusion.fusion", "KinectFusion"),
    "FusionConfig": ("vkfusion.config", "FusionConfig"),
    "TrackingResult": ("vkfusion.fusion", "TrackingResult"),
}

__all__ = ["Intrinsics", "Frame", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        value = getattr(import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'vkfusion' has no attribute {name!r}")
