"""PlyStream: a binary little-endian PLY mesh written piece by piece, of any size.

Vertices (x y z, nx ny nz float32, and with colour red green blue alpha uchar, as trimesh writes
them) go into the file as they come; triangles (uchar count 3, int32 indices) into a side file
next to it, appended when the stream closes, after which the header's counts are filled in (they
are fixed-width fields, so the header keeps its length). The file appears under its name only when
complete (vkfusion.io.files.atomic_output); on any failure nothing is left behind.
"""
from __future__ import annotations

import os
import shutil
from contextlib import ExitStack
from pathlib import Path
from typing import Optional

import numpy as np

from .files import atomic_output

COUNT_WIDTH = 12  # digits of the vertex and face counts in the header


def _header(vertices: int, faces: int, color: bool) -> bytes:
    lines = ["ply", "format binary_little_endian 1.0", "comment vkfusion streamed mesh",
             f"element vertex {vertices:>{COUNT_WIDTH}}",
             "property float x", "property float y", "property float z",
             "property float nx", "property float ny", "property float nz"]
    if color:
        lines += ["property uchar red", "property uchar green", "property uchar blue", "property uchar alpha"]
    lines += [f"element face {faces:>{COUNT_WIDTH}}", "property list uchar int vertex_indices", "end_header"]
    return ("\n".join(lines) + "\n").encode("ascii")


class PlyStream:
    """with PlyStream(path, color) as ply: ply.add(positions, normals, colors, triangles)."""

    def __init__(self, path: "str | os.PathLike[str]", color: bool) -> None:
        self.path = Path(path)
        self.color = bool(color)
        self.vertices = 0
        self.faces = 0
        vertex = [("p", "<f4", 3), ("n", "<f4", 3)] + ([("c", "u1", 4)] if self.color else [])
        self._vertex_dtype = np.dtype(vertex)
        self._face_dtype = np.dtype([("count", "u1"), ("v", "<i4", 3)])

    def __enter__(self) -> "PlyStream":
        self._stack = ExitStack()
        tmp = self._stack.enter_context(atomic_output(self.path))
        self._tmp = tmp
        self._faces_path = tmp.with_name(tmp.name + ".faces")
        self._stack.callback(lambda: self._faces_path.unlink(missing_ok=True))
        self._out = self._stack.enter_context(open(tmp, "wb"))
        self._face_file = self._stack.enter_context(open(self._faces_path, "w+b"))
        self._out.write(_header(0, 0, self.color))
        return self

    def add(self, positions: np.ndarray, normals: np.ndarray, colors: Optional[np.ndarray],
            triangles: np.ndarray) -> None:
        """positions, normals (V, 3) float32; colors (V,) packed RGBA uint32 (ignored without
        colour); triangles (F, 3) int, indices into all vertices added so far and these."""
        v = np.empty(len(positions), self._vertex_dtype)
        v["p"], v["n"] = positions, normals
        if self.color:
            packed = np.zeros(len(positions), np.uint32) if colors is None else np.asarray(colors, np.uint32)
            v["c"] = packed.view(np.uint8).reshape(-1, 4)
            v["c"][:, 3] = 255
        self._out.write(v.tobytes())
        f = np.empty(len(triangles), self._face_dtype)
        f["count"], f["v"] = 3, triangles
        self._face_file.write(f.tobytes())
        self.vertices += len(positions)
        self.faces += len(triangles)

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            try:
                self._face_file.seek(0)
                shutil.copyfileobj(self._face_file, self._out, 1 << 22)
                self._out.seek(0)
                self._out.write(_header(self.vertices, self.faces, self.color))
                self._out.flush()
                os.fsync(self._out.fileno())
            except BaseException as failure:  # e.g. the disk filled up: nothing is left behind
                if not self._stack.__exit__(type(failure), failure, failure.__traceback__):
                    raise
                return False
        return bool(self._stack.__exit__(exc_type, exc, tb))
