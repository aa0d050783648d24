"""`vkfusion ar`: augmented reality on the fused model (the KinectFusion demo).

A virtual cube is anchored on the dominant horizontal plane (RANSAC on the raycast vertex/normal
maps, `plane`) or on a clicked surface point (`anchor`); a burst of balls falls under gravity
(along minus the plane normal) and bounces off the fused surface (`particles`, reading the TSDF
through `field.sample_sdf` on a host copy refreshed every few frames). `compositor` writes the
model's raycast depth into the GL depth buffer so fused geometry occludes the virtual objects.
GL needs: OpenGL 3.3 core, nothing more (see `vkfusion.viewer`).
"""
from __future__ import annotations

from pathlib import Path

from ..config import FusionConfig
from ..loaders.base import DataLoader


def build_ar(loader: DataLoader, config: FusionConfig, save_dir: Path = Path("vkfusion-ar"), device=None,
             place_after: int = 5, n_balls: int = 200):
    """An ARScene fusing `loader` with `config`; anchor and balls appear after place_after frames."""
    from ..fusion import KinectFusion
    from ..viewer.worker import FusionWorker
    from .scene import ARScene
    from .world import ARWorld

    fusion = KinectFusion(loader.intrinsics, config, device)
    world = ARWorld(place_after=place_after, n_balls=n_balls)
    return ARScene(FusionWorker(fusion, iter(loader), world.after_frame), world, save_dir, config.depth_max_m)


__all__ = ["build_ar"]
