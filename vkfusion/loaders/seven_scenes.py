"""Microsoft 7-Scenes sequence folders (frame-NNNNNN.depth.png / .pose.txt / .color.png|jpg)."""
from __future__ import annotations

from .frame_folder import FrameFolderLoader

INVALID_RAW = 65535


class SevenScenesLoader(FrameFolderLoader):
    """7-Scenes sequence folder (vkfusion.loaders.frame_folder layout): depth in millimetres, raw
    65535 and 0 invalid. Colour is from a different, unregistered camera: None unless
    load_color=True.
    """

    format_name = "7scenes"
    color_registered = False
    depth_raw_max = INVALID_RAW - 1
    camera_hint = " (7-Scenes' Kinect: --intrinsics 585,585,320,240)"
