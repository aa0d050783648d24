"""vkfusion.synthetic: the project's own analytic RGB-D test scenes (no downloads, pure numpy).

RoomScene: exact SDF room with objects, albedo, true mesh (scene axes: z up, floor z = 0).
render: exact pinhole depth / albedo / normals of a scene from a camera-to-world pose.
NoiseModel: Kinect v1-like depth noise; FailureSpec: dropout burst plus trajectory jump.
SyntheticSequence: deterministic frames (depth_m, color, T_world_cam, timestamp_s).
house: a 16 x 10 m four-room house (HouseScene), a hand-held loop through it, its sequence.
"""
from .house import HouseScene, house_scene, house_sequence, house_true_mesh, house_walk
from .noise import NoiseModel
from .primitives import Box, Cylinder, Primitive, Sphere, Torus
from .render import Render, render
from .scene import RoomScene
from .sequence import FailureSpec, SyntheticSequence
from .trajectory import look_at

__all__ = [
    "SyntheticSequence", "NoiseModel", "FailureSpec", "RoomScene", "Render", "render", "look_at",
    "Primitive", "Sphere", "Box", "Cylinder", "Torus",
    "HouseScene", "house_scene", "house_walk", "house_sequence", "house_true_mesh",
]
