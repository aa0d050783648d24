"""Python face of the Vulkan engine: device listing, the shared context, validation messages.

Contexts are cached per device selector so that every stage of one run shares one VkDevice.
`VKFUSION_DEVICE` (index or name substring) picks the device, `VKFUSION_VALIDATION=1` enables
the Khronos validation layer; its messages are collected and returned by `validation_messages()`.
"""
from __future__ import annotations

import threading
from typing import Any, Optional

from . import _native
from ._native import CommandStream, Buffer, Kernel, VulkanError

Context = _native.Context

__all__ = [
    "Buffer", "CommandStream", "Context", "Kernel", "VulkanError",
    "default_context", "devices", "validation_messages", "clear_validation_messages",
]

_lock = threading.Lock()
_contexts: dict[str, Context] = {}


def default_context(device: Optional[str | int | Context] = None) -> Context:
    """The shared Context for `device` (index, name substring, a Context, or None for the default choice)."""
    if isinstance(device, Context):
        return device
    key = "" if device is None else str(device)
    with _lock:
        if key not in _contexts:
            _contexts[key] = Context(device=key)
        return _contexts[key]


def devices(selector: Optional[str | int] = None) -> list[dict[str, Any]]:
    """Every Vulkan device with name, type, driver, API version, limits, heaps, and whether it was
    selected (`selected`) or why not (`rejected_reason`).

    Raises ValueError when `selector` (or VKFUSION_DEVICE) matches no suitable device.
    """
    return _native.list_devices("" if selector is None else str(selector))


def validation_messages() -> list[str]:
    """Messages the validation layer reported since the last clear (empty when validation is off)."""
    return list(_native.validation_messages())


def clear_validation_messages() -> None:
    _native.clear_validation_messages()
