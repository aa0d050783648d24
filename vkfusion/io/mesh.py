"""Mesh export."""
from __future__ import annotations

import os
from pathlib import Path

from .files import atomic_output

_FORMATS = {".ply": "ply", ".obj": "obj", ".glb": "glb"}
MESH_FORMATS = tuple(_FORMATS.values())  # `run --mesh-format`: ply streams any size, obj and glb are held whole


def save_mesh(mesh: "trimesh.Trimesh", path: "str | os.PathLike[str]") -> Path:
    """Write `mesh` to `path`, format chosen by the extension; return the path.

    .ply: binary little-endian PLY with vertex normals, and vertex colours when the mesh has them.
    .obj: Wavefront OBJ (with vertex normals).  .glb: binary glTF.
    Any other extension raises ValueError. The file is written under a temporary name and renamed.
    """
    import trimesh  # here, not at import: the command line starts without it (1-2 s)

    path = Path(path)
    file_type = _FORMATS.get(path.suffix.lower())
    if file_type is None:
        raise ValueError(f"{path}: unknown mesh extension {path.suffix!r}; use one of {sorted(_FORMATS)}")
    if file_type == "ply":
        data = trimesh.exchange.ply.export_ply(mesh, encoding="binary", vertex_normal=True)
    elif file_type == "obj":
        data = trimesh.exchange.obj.export_obj(mesh, include_normals=True)
    else:
        data = trimesh.exchange.gltf.export_glb(trimesh.Scene(mesh))
    mode = "w" if isinstance(data, str) else "wb"
    with atomic_output(path) as tmp, open(tmp, mode) as f:
        f.write(data)
    return path


def ply_vertex_count(path: "str | os.PathLike[str]") -> int:
    """The vertex count a PLY file's header declares (its `element vertex N` line)."""
    with open(path, "rb") as f:
        for line in f:
            words = line.split()
            if words[:2] == [b"element", b"vertex"]:
                return int(words[2])
            if words == [b"end_header"]:
                break
    raise ValueError(f"{path}: no vertex element in the PLY header")


def save_point_cloud(path: "str | os.PathLike[str]", points, normals, colors=None) -> Path:
    """Write points (N, 3) with unit normals (N, 3) and optional RGB colours (N, 3) uint8 as a binary
    little-endian PLY point cloud (no faces), atomically; return the path."""
    import numpy as np

    from .ply_stream import PlyStream

    points = np.asarray(points, np.float32).reshape(-1, 3)
    normals = np.asarray(normals, np.float32).reshape(-1, 3)
    packed = None
    if colors is not None:
        rgba = np.full((len(points), 4), 255, np.uint8)
        rgba[:, :3] = np.asarray(colors, np.uint8).reshape(-1, 3)
        packed = rgba.view(np.uint32).ravel()
    with PlyStream(path, color=colors is not None) as ply:
        ply.add(points, normals, packed, np.zeros((0, 3), np.int32))
    return Path(path)
