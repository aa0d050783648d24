"""AR demo: plane detection, occlusion by the fused model, balls resting on the floor, headless run."""
import numpy as np
import pytest
import trimesh
from PIL import Image

from conftest import MAPS, small_config, synthetic_loader
from vkfusion.ar.anchor import ball_mesh
from vkfusion.ar.compositor import ARCompositor
from vkfusion.ar.field import TSDFField, sample_sdf
from vkfusion.ar.plane import detect_dominant_plane
from vkfusion.ar.world import ARWorld
from vkfusion.viewer.handoff import model_surface_maps
from vkfusion.viewer.renderer import Canvas

GREY = 77


@pytest.fixture(scope="module")
def maps(fused):
    seq, fusion, result = fused
    return model_surface_maps(fusion.volume, seq.intrinsics, result.T_world_cam)


def test_dominant_plane_is_the_floor(fused, maps):
    seq = fused[0]
    plane = detect_dominant_plane(maps[0], maps[1])
    n_true, d_true = seq.floor_plane_cam0()
    assert np.degrees(np.arccos(np.clip(plane.normal @ n_true, -1, 1))) < 2.0
    assert abs(plane.d - d_true) < 0.02


def test_plane_detection_rejects_bad_maps():
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        detect_dominant_plane(np.zeros((4, 4, 3)), np.zeros((4, 4)))
    assert detect_dominant_plane(np.full((8, 8, 3), np.nan), np.full((8, 8, 3), np.nan)) is None


def test_sample_sdf_of_an_analytic_plane():
    origin, voxel = np.zeros(3), 0.02
    centres = (np.arange(20) + 0.5) * voxel
    sdf = np.clip(np.broadcast_to(centres[None, None, :] - 0.2, (20, 20, 20)), -0.06, 0.06).astype(np.float32)
    field = TSDFField(np.ascontiguousarray(sdf), origin, voxel, 0.06)
    dist, normal = sample_sdf(field, np.array([[0.2, 0.2, 0.23], [0.1, 0.3, 0.185], [5.0, 5.0, 5.0]]))
    np.testing.assert_allclose(dist, [0.03, -0.015, 0.06], atol=1e-9)
    np.testing.assert_allclose(normal[:2], [[0, 0, 1], [0, 0, 1]], atol=1e-9)


def _ar_image(fused, maps, gl, depth_along_ray_m):
    """A 6 cm magenta cube on the ray of pixel (80, 10) at camera z = wall z + offset, over grey."""
    seq, fusion, result = fused
    ctx, painter = gl
    u, v = 80, 10
    z_wall = float(maps[2][v, u])
    assert z_wall > 0, "pixel (80, 10) must see the fused back wall"
    intr = seq.intrinsics
    z = z_wall + depth_along_ray_m
    p_cam = np.array([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z, 1.0])
    T = np.eye(4)
    T[:3, 3] = (result.T_world_cam @ p_cam)[:3]
    cube = trimesh.creation.box((0.06, 0.06, 0.06), transform=T)
    canvas = Canvas(ctx, intr.width, intr.height)
    canvas.begin()
    background = np.full((intr.height, intr.width, 3), GREY, np.uint8)
    ARCompositor(intr, ball_mesh()).draw(painter, background, maps[2], result.T_world_cam, anchor_mesh=cube)
    return canvas.read()[v, u].astype(int)


def test_object_behind_the_wall_is_hidden_and_in_front_is_visible(fused, maps, gl):
    behind = _ar_image(fused, maps, gl, +0.25)
    front = _ar_image(fused, maps, gl, -0.25)
    np.testing.assert_array_equal(behind, [GREY, GREY, GREY])
    assert front[0] > front[1] + 40 and front[2] > front[1] + 40, f"front cube pixel {front} is not magenta"


def test_balls_come_to_rest_on_the_floor(fused, maps):
    seq, fusion, _ = fused
    world = ARWorld(n_balls=120)
    world.maps = maps
    world.place(fusion)
    world.burst(fusion)
    spawned = len(world.particles)
    assert spawned == 120
    for _ in range(75):  # 2.5 s of simulated time
        world.step_physics(world.field)
    before = world.particles.positions.copy()
    for _ in range(15):  # 0.5 s more
        world.step_physics(world.field)
    n, d = seq.floor_plane_cam0()
    bottoms = world.particles.positions @ n + d - world.particles.radius_m
    assert len(bottoms) >= 0.9 * spawned, "most balls must stay on the fused floor"
    assert np.all(np.abs(bottoms) < 0.02), f"ball bottoms from the floor: {np.sort(bottoms)[[0, -1]]}"
    # At rest: a resting ball's velocity still holds up to two physics substeps of gravity between
    # contacts (0.16 m/s), so rest is judged by where the balls are, not how fast they move. A ball
    # or two at the ragged edge of a floor fused from 8 frames of 160 x 120 may still creep there
    # (measured: one moved 1.05 cm, 1.5 cm into the floor's edge); none may move 2 cm.
    assert len(before) == len(bottoms)
    moved = np.linalg.norm(world.particles.positions - before, axis=1)
    assert np.sum(moved >= 0.01) <= 2 and np.all(moved < 0.02), f"moved in the last 0.5 s (m): {np.sort(moved)[-5:]}"


@pytest.mark.parametrize("map_kind", MAPS)
def test_ar_headless_run_shows_anchor_and_balls(tmp_path, map_kind):
    from vkfusion.ar import build_ar
    from vkfusion.viewer.headless import run_headless

    scene = build_ar(synthetic_loader(8), small_config(map_kind), place_after=3, n_balls=150)
    paths = run_headless(scene, tmp_path)
    assert len(paths) == 8
    payload = scene.worker.latest().payload
    assert payload["anchor"] is not None and len(payload["balls"]) > 100
    with Image.open(paths[-1]) as png:
        rgb = np.asarray(png).astype(int)
    magenta = (rgb[..., 0] > 150) & (rgb[..., 2] > 150) & (rgb[..., 1] < 100)
    assert magenta.sum() > 30, "the anchored cube should be visible"
