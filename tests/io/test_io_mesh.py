"""save_mesh: PLY (binary, normals, colours), OBJ, GLB; unknown extension."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from vkfusion.io import save_mesh


@pytest.fixture
def mesh():
    m = trimesh.creation.box()
    m.visual.vertex_colors = np.tile([255, 0, 0, 255], (len(m.vertices), 1)).astype(np.uint8)
    return m


def test_ply_is_binary_with_normals_and_colours(tmp_path, mesh):
    path = save_mesh(mesh, tmp_path / "m.ply")
    header = path.read_bytes().split(b"end_header")[0].decode()
    assert "binary_little_endian" in header and "property float nx" in header and "property uchar red" in header
    back = trimesh.load(path, process=False)
    assert len(back.vertices) == len(mesh.vertices)
    assert np.all(back.visual.vertex_colors[:, 0] == 255)


@pytest.mark.parametrize("suffix", [".obj", ".glb"])
def test_obj_and_glb(tmp_path, mesh, suffix):
    path = save_mesh(mesh, tmp_path / f"m{suffix}")
    loaded = trimesh.load(path, force="mesh")
    assert len(loaded.faces) == len(mesh.faces)


def test_unknown_extension(tmp_path, mesh):
    with pytest.raises(ValueError, match="unknown mesh extension"):
        save_mesh(mesh, tmp_path / "m.stl")
