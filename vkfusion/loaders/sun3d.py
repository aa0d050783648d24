"""SUN3D sequence folders as 3DMatch publishes them: frame-NNNNNN.{color,depth}.png + .pose.txt,
camera-intrinsics.txt in the folder or (usually) in the folder above the sequences."""
from __future__ import annotations

from .frame_folder import FrameFolderLoader


class SUN3DLoader(FrameFolderLoader):
    """SUN3D sequence folder (vkfusion.loaders.frame_folder layout): depth in millimetres, 0
    invalid; colour registered to depth (loaded by default); poses from SUN3D's structure from
    motion (approximate, not motion-capture ground truth).
    """

    format_name = "sun3d"
    color_registered = True
