"""RGB-D data loaders: every source yields vkfusion.Frame objects through DataLoader.

RealSenseLoader (needs pyrealsense2) and SyntheticLoader (needs vkfusion.synthetic) import
their dependencies only when constructed.
"""
from .base import DataLoader
from .detect import detect_format, open
from .icl_nuim import ICLNUIMLoader
from .realsense import RealSenseLoader
from .redwood import RedwoodLoader
from .replica import ReplicaLoader
from .seven_scenes import SevenScenesLoader
from .sun3d import SUN3DLoader
from .synthetic import SyntheticLoader
from .tum import TUMLoader

__all__ = ["DataLoader", "open", "detect_format", "TUMLoader", "SevenScenesLoader", "SUN3DLoader", "ICLNUIMLoader",
           "RedwoodLoader", "ReplicaLoader", "RealSenseLoader", "SyntheticLoader"]
