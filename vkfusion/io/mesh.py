"""Mesh export."""
from __future__ import annotations

import os
from pathlib import Path

from .files import atomic_output

_FORMATS = {".ply": "ply", ".obj": "obj", ".glb": "glb"}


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
