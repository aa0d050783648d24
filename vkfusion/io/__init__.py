"""File I/O: trajectories and meshes."""
from .mesh import save_mesh
from .trajectory import read_trajectory, write_trajectory

__all__ = ["read_trajectory", "write_trajectory", "save_mesh"]
