"""RGB-D data loaders: every source yields vkfusion.Frame objects through DataLoader."""
from .base import DataLoader
from .icl_nuim import ICLNUIMLoader
from .redwood import RedwoodLoader
from .replica import ReplicaLoader
from .seven_scenes import SevenScenesLoader
from .tum import TUMLoader

__all__ = ["DataLoader", "TUMLoader", "SevenScenesLoader", "ICLNUIMLoader", "RedwoodLoader", "ReplicaLoader"]
