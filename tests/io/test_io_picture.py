"""vkfusion.io.picture.splat_picture and run.write_picture's choice of it for a streamed map."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from vkfusion.io.picture import splat_picture
from vkfusion.run import write_picture

VIEW = dict(up=(0.0, 1.0, 0.0), fov_y_deg=90.0, width=9, height=7, near_m=0.1, far_m=10.0)


def test_a_point_lands_on_its_pixel_and_the_nearest_wins():
    """Looking down -z from the origin (9 x 7, 90 degrees: focal 3.5 px, centre (4.5, 3.5)): a
    point 2 m ahead at x = 1 m lands 1.75 px right of the centre, in column 6 of row 3; of two on
    one pixel the nearer shows its colour."""
    points = np.array([[1.0, 0.0, -2.0], [0.0, 0.0, -3.0], [0.0, 0.0, -1.0]])
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8)
    image = splat_picture(points, None, colors, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), **VIEW)
    assert image.shape == (7, 9, 3) and image.dtype == np.uint8
    assert tuple(image[3, 6]) == (255, 0, 0)
    assert tuple(image[3, 4]) == (0, 0, 255)  # the nearer of the two on the axis
    assert np.count_nonzero(image.any(axis=-1)) == 2


def test_points_behind_beyond_or_outside_draw_nothing_and_shading_follows_the_normal():
    points = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -20.0], [50.0, 0.0, -1.0], [0.0, 0.0, -2.0]])
    normals = np.array([[0.0, 0.0, 1.0]] * 3 + [[0.0, 0.0, -1.0]])
    image = splat_picture(points, normals, None, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), **VIEW)
    assert np.count_nonzero(image.any(axis=-1)) == 1
    assert tuple(image[3, 4]) == (255, 255, 255)  # facing the eye, either orientation
    side = splat_picture(points[3:], np.array([[1.0, 0.0, 0.0]]), None, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), **VIEW)
    assert tuple(side[3, 4]) == (51, 51, 51)  # edge on: the 0.2 ambient
    with pytest.raises(ValueError, match="colors or normals"):
        splat_picture(points, None, None, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), **VIEW)


class _Map:
    """What write_picture reads of a map: a 2 m box, host_blocks, and a raycast that sees nothing."""

    def __init__(self, host_blocks: int) -> None:
        self.host_blocks, self.has_color, self.renders = host_blocks, False, 0

    def bounds_m(self):
        return np.array([-1.0, -1.0, 1.0]), np.array([1.0, 1.0, 3.0])

    def render(self, eye, target, mode, **view):
        self.renders += 1
        return np.zeros((view["height"], view["width"], 3), np.uint8), None


@pytest.mark.parametrize("host_blocks", [0, 12])
def test_a_streamed_map_is_drawn_from_its_mesh(tmp_path, host_blocks):
    """With blocks in host memory the picture comes from the written mesh (the map's raycast
    would see only the device's blocks); without, from the map."""
    from PIL import Image

    mesh_path = tmp_path / "mesh.ply"
    trimesh.creation.box(extents=(1.5, 1.5, 1.5)).apply_translation((0.0, 0.0, 2.0)).export(mesh_path)
    fusion = SimpleNamespace(volume=_Map(host_blocks), color_frames=0)
    write_picture(fusion, tmp_path / "render.png", 80, 60, mesh_path=mesh_path)
    image = np.asarray(Image.open(tmp_path / "render.png"))
    assert fusion.volume.renders == (0 if host_blocks else 1)
    assert (np.count_nonzero(image.any(axis=-1)) > 0) == bool(host_blocks)
