"""Image reading shared by the file-based loaders (Pillow), with DataError on bad files."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..errors import DataError

PathLike = Union[str, "os.PathLike[str]"]
_DEPTH_MODES = ("I;16", "I;16L", "I;16B", "I")
_EIGHT_BIT_MODES = ("1", "L", "P", "LA", "PA")


def _open(path: Path) -> Image.Image:
    try:
        with Image.open(path) as image:
            image.load()
    except FileNotFoundError:
        raise DataError(path, "image file not found") from None
    except UnidentifiedImageError:
        raise DataError(path, "not a readable image (unknown or corrupt file format)") from None
    except (OSError, SyntaxError, ValueError) as e:
        raise DataError(path, f"unreadable or truncated image ({e})") from None
    return image


def read_depth_png(path: PathLike) -> np.ndarray:
    """Raw depth image -> (H, W) uint16 sensor units (0 usually invalid).

    Accepts single-channel 16-bit images only; 8-bit, colour, truncated and non-image files
    raise DataError naming the file.
    """
    path = Path(path)
    image = _open(path)
    if image.mode in _EIGHT_BIT_MODES:
        raise DataError(path, f"8-bit image (mode {image.mode}); expected a 16-bit single-channel depth PNG")
    if image.mode not in _DEPTH_MODES:
        raise DataError(path, f"colour or multi-channel image (mode {image.mode}); expected a 16-bit depth PNG")
    raw = np.asarray(image)
    if raw.dtype != np.uint16:
        if raw.min() < 0 or raw.max() > 65535:
            raise DataError(path, f"depth values {raw.min()}..{raw.max()} do not fit 16 bits")
        raw = raw.astype(np.uint16)
    return raw


def read_color(path: PathLike) -> np.ndarray:
    """Colour image -> (H, W, 3) uint8 RGB; greyscale is replicated, alpha dropped.

    16-bit images, truncated and non-image files raise DataError naming the file.
    """
    path = Path(path)
    image = _open(path)
    if image.mode in _DEPTH_MODES or image.mode.startswith("I;16"):
        raise DataError(path, f"16-bit image (mode {image.mode}) where an 8-bit colour image was expected")
    return np.asarray(image.convert("RGB"))

