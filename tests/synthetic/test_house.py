"""vkfusion.synthetic.house: the building-size scenes (issue #22) in both layouts, their walks and sequences."""
import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from vkfusion.camera import Intrinsics
from vkfusion.synthetic import RoomScene, surface
from vkfusion.synthetic.house import (HOUSE_INFO_FILE, LAYOUTS, REVISIT_M, house_layout, house_scene, house_sequence,
                                      house_true_mesh, house_walk, layout_of_folder)
from vkfusion.synthetic.render import camera_rays, render
from vkfusion.tracking.health import rotation_angle_deg

SMALL = Intrinsics(80, 60, 525.0 / 8, 525.0 / 8, 39.5, 29.5)


# Per layout: the rooms the walk passes through in order (on past the start for REVISIT_M), the
# same for the reversed walk, the loop's length (m) and its true surface's area (m^2).
EXPECTED = {
    "ring": (["living", "bedroom", "study", "kitchen", "living", "bedroom"],
             ["living", "kitchen", "study", "bedroom", "living"], 28.9, (600.0, 700.0)),
    "hall": (["dining", "lounge", "office", "hall", "dining"],
             ["dining", "hall", "office", "lounge", "dining", "hall"], 29.9, (560.0, 640.0)),
}


@pytest.fixture(scope="module", params=sorted(LAYOUTS))
def layout(request):
    return request.param


@pytest.fixture(scope="module")
def scene(layout):
    return house_scene(layout)


@pytest.fixture(scope="module")
def walk(layout):
    return house_walk(layout=layout)


def _components(scene, z_m: float, block_doors: bool, step_m: float = 0.05) -> list[int]:
    """Labels of the free-space components (at height z_m, on a step_m grid) holding each room's centre."""
    size = scene.layout.size_m
    xs = np.arange(-size[0] / 2 + step_m / 2, size[0] / 2, step_m)
    ys = np.arange(-size[1] / 2 + step_m / 2, size[1] / 2, step_m)
    grid = np.stack(np.meshgrid(xs, ys, [z_m], indexing="ij"), axis=-1)[:, :, 0]
    free = scene.sdf(grid) > 0.0
    if block_doors:
        for d in scene.doorways:
            free &= np.linalg.norm(grid[..., :2] - d.centre_xy_m, axis=-1) > 0.8
    labels, _ = ndimage.label(free)
    ij = [np.round((r.centre_xy_m + np.array(size[:2]) / 2 - step_m / 2) / step_m).astype(int)
          for r in scene.layout.rooms]
    return [int(labels[i, j]) for i, j in ij]


def test_rooms_are_joined_only_through_doorways(scene):
    rooms = scene.layout.rooms
    assert len(rooms) >= 4 and len(scene.doorways) >= 4
    open_doors = _components(scene, 1.0, block_doors=False)
    assert open_doors[0] > 0 and len(set(open_doors)) == 1, open_doors
    assert len(set(_components(scene, 1.0, block_doors=True))) == len(rooms)
    assert len(set(_components(scene, 2.5, block_doors=False))) == len(rooms)  # above the doorways


@pytest.mark.parametrize("name,door", [(name, d) for name in sorted(LAYOUTS) for d in LAYOUTS[name].doorways],
                         ids=lambda v: v if isinstance(v, str) else "-".join(v.rooms))
def test_a_segment_through_the_wall_hits_it_through_the_doorway_not(name, door):
    scene = house_scene(name)
    a = door.normal_axis
    t = np.linspace(-1.0, 1.0, 401)

    def segment(along_m: float, z_m: float) -> np.ndarray:
        p = np.zeros((len(t), 3))
        p[:, a] = door.centre_xy_m[a] + t
        p[:, 1 - a] = door.centre_xy_m[1 - a] + along_m
        p[:, 2] = z_m
        return p

    rooms = scene.room_of(segment(0.0, 1.4)[[0, -1]])
    assert sorted(rooms) == sorted(door.rooms)
    assert scene.sdf(segment(0.0, 1.4)).min() == pytest.approx(door.width_m / 2, abs=1e-9)
    assert scene.sdf(segment(0.0, 0.3)).min() > 0.3
    for along_m in (-0.8, 0.8):
        assert scene.sdf(segment(along_m, 1.4)).min() < -0.05
    assert scene.sdf(segment(0.0, door.height_m + 0.2)).min() < -0.05  # the lintel


def test_furniture_in_every_room_and_solids_are_textured(scene):
    furniture = [p for p in scene.primitives[1:] if p.name not in ("wall", "lintel")]
    rooms = scene.room_of(np.array([p.center_m for p in furniture]))
    counts = {r.name: int(np.sum(rooms == r.name)) for r in scene.layout.rooms}
    assert sum(counts.values()) == len(furniture) and min(counts.values()) >= 7, counts
    kinds = {type(p).__name__ for p in scene.primitives}
    assert {"Box", "Cylinder", "Sphere"} <= kinds


def test_walk_visits_every_room_and_comes_back(scene, walk, layout):
    c = walk[:, :3, 3]
    assert walk.shape == (1800, 4, 4) and np.allclose(np.linalg.det(walk[:, :3, :3]), 1.0)
    rooms = [r for r in scene.room_of(c) if r]  # '' within a wall's thickness
    order = [r for k, r in enumerate(rooms) if k == 0 or r != rooms[k - 1]]
    assert order == EXPECTED[layout][0]  # on past the start
    assert set(order) == set(scene.rooms)
    back = _return_frame(walk)
    assert back > 1500 and np.linalg.norm(c[back] - c[0]) < 0.05
    assert rotation_angle_deg(walk[back, :3, :3].T @ walk[0, :3, :3]) < 3.0
    first_pass = np.linalg.norm(c[:back // 2] - c[-1], axis=1)  # and on along the start for REVISIT_M
    assert first_pass.min() < 0.05 and first_pass.argmin() * 31.0 / 1800 > REVISIT_M - 0.5
    clearance = scene.sdf(c)
    assert clearance.min() >= 0.3, (clearance.min(), clearance.argmin())
    assert 1.2 <= c[:, 2].min() and c[:, 2].max() <= 1.6


def test_walk_is_hand_held_pace(walk, layout):
    step_m = np.linalg.norm(np.diff(walk[:, :3, 3], axis=0), axis=1)
    turn_deg = np.array([rotation_angle_deg(a[:3, :3].T @ b[:3, :3]) for a, b in zip(walk[:-1], walk[1:])])
    speed, rate = step_m * 30.0, turn_deg * 30.0
    loop_m = EXPECTED[layout][2]
    assert loop_m - 1.0 + REVISIT_M <= step_m.sum() <= loop_m + 1.0 + REVISIT_M, step_m.sum()
    assert 0.4 < np.median(speed) < 0.6 and 0.2 < speed.min() and speed.max() < 0.8, (speed.min(), speed.max())
    assert rate.max() < 60.0 and np.median(rate) < 20.0, (np.median(rate), rate.max())
    forward = walk[:, :3, 2]
    assert np.all(forward[:, 2] < 0.0) and np.all(forward[:, 2] > -0.3)  # 10 +- 4 degrees down, shaken
    assert not np.allclose(walk, house_walk(seed=1, layout=layout))


def _return_frame(walk: np.ndarray) -> int:
    """The frame of the second half nearest the first frame's position: where the loop closes."""
    half = len(walk) // 2
    return half + int(np.argmin(np.linalg.norm(walk[half:, :3, 3] - walk[0, :3, 3], axis=1)))


def test_the_returning_walk_sees_what_the_first_frame_saw(scene, walk):
    back = walk[_return_frame(walk)]
    first, last = render(scene, SMALL, walk[0]), render(scene, SMALL, back)
    rays = camera_rays(SMALL)
    p_world = back[:3, :3] @ (rays * last.depth_m.reshape(-1, 1)).T + back[:3, 3:4]
    p0 = walk[0, :3, :3].T @ (p_world - walk[0, :3, 3:4])
    u = np.round(SMALL.fx * p0[0] / p0[2] + SMALL.cx).astype(int)
    v = np.round(SMALL.fy * p0[1] / p0[2] + SMALL.cy).astype(int)
    inside = (p0[2] > 0) & (u >= 0) & (u < SMALL.width) & (v >= 0) & (v < SMALL.height)
    agree = np.zeros(len(u), bool)
    agree[inside] = np.abs(first.depth_m[v[inside], u[inside]] - p0[2, inside]) < 0.05
    assert agree.mean() > 0.85, agree.mean()


@pytest.mark.parametrize("name,index", [("ring", 0), ("ring", 300), ("ring", 600), ("ring", 1200),
                                        ("hall", 300), ("hall", 1300)])
def test_rendered_depth_lies_on_the_surface_and_stops_at_5_m(name, index):
    scene, clean = house_scene(name), house_sequence(80, 60, noise=None, layout=name)
    depth, color, T, _ = clean.frame(index)
    exact = clean.render(index).depth_m
    np.testing.assert_array_equal(depth, np.where(exact <= 5.0, exact, 0.0).astype(np.float32))
    valid = depth > 0
    assert valid.mean() > 0.3 and depth.max() <= 5.0
    points = T[:3, :3] @ (camera_rays(clean.intrinsics)[valid.ravel()] * exact[valid].reshape(-1, 1)).T + T[:3, 3:4]
    assert np.abs(scene.sdf(points.T)).max() < 1e-4
    assert len(np.unique(color.reshape(-1, 3), axis=0)) >= 6


def test_noisy_sequence_is_kinect_like_within_5_m():
    walk, seq = house_walk(), house_sequence(80, 60)
    np.testing.assert_array_equal(seq.poses, walk)
    depths = [seq.frame(i)[0] for i in (0, 600)]
    for depth, exact in zip(depths, (seq.render(0).depth_m, seq.render(600).depth_m)):
        valid = depth > 0
        assert 0.3 < valid.mean() and depth[valid].min() >= 0.4 and depth.max() <= 5.0
        near = valid & (exact < 4.5)
        err = np.abs(depth[near] - exact[near])
        assert 0.0005 < np.median(err) < 0.05
    assert np.any((seq.render(600).depth_m > 5.0))  # the limit takes something away


def test_true_mesh_lies_on_the_sdf_zero_set(scene, layout):
    spacing = 0.1
    mesh = house_true_mesh(spacing, layout)
    assert mesh.is_watertight
    d = np.abs(scene.sdf(mesh.vertices))
    assert np.median(d) < 1e-3 * spacing and d.max() < 0.5 * spacing, (np.median(d), d.max())
    size = np.array(scene.layout.size_m)
    np.testing.assert_allclose(mesh.bounds, [[-size[0] / 2, -size[1] / 2, 0.0], size * [0.5, 0.5, 1.0]], atol=spacing)
    low, high = EXPECTED[layout][3]
    assert low < mesh.area < high, mesh.area
    c, n = mesh.triangles_center, mesh.face_normals
    assert (scene.sdf(c + 1e-3 * n) > scene.sdf(c - 1e-3 * n)).mean() > 0.99
    again = house_true_mesh(spacing, layout)
    assert again is not mesh and len(again.faces) == len(mesh.faces)


def test_marching_cubes_in_tiles_is_the_one_tile_mesh(monkeypatch):
    room = RoomScene()
    whole = surface.sparse_marching_cubes(room.sdf, room.room_min_m, room.room_max_m, 0.04)
    monkeypatch.setattr(surface, "TILE_BLOCKS", 3)
    tiled = surface.sparse_marching_cubes(room.sdf, room.room_min_m, room.room_max_m, 0.04)
    assert tiled.is_watertight and len(tiled.faces) == len(whole.faces)
    assert len(tiled.vertices) == len(whole.vertices)
    # the same vertices, up to marching_cubes' float32 positions within each tile
    assert cKDTree(whole.vertices).query(tiled.vertices)[0].max() < 1e-6
    assert tiled.area == pytest.approx(whole.area, rel=1e-6)


def test_the_reversed_walk_goes_round_the_other_way_and_comes_back(scene, layout):
    walk = house_walk(seed=1, reverse=True, layout=layout)
    c = walk[:, :3, 3]
    rooms = [r for r in scene.room_of(c) if r]
    assert [r for k, r in enumerate(rooms) if k == 0 or r != rooms[k - 1]] == EXPECTED[layout][1]
    assert np.allclose(c[0], house_walk(seed=1, layout=layout)[0, :3, 3], atol=0.02)  # the same start
    back = _return_frame(walk)
    assert back > 1500 and np.linalg.norm(c[back] - c[0]) < 0.05
    assert rotation_angle_deg(walk[back, :3, :3].T @ walk[0, :3, :3]) < 3.0
    assert scene.sdf(c).min() >= 0.3 and 1.2 <= c[:, 2].min() and c[:, 2].max() <= 1.6
    step_m = np.linalg.norm(np.diff(c, axis=0), axis=1)
    loop_m = EXPECTED[layout][2]
    assert loop_m - 1.0 + REVISIT_M <= step_m.sum() <= loop_m + 1.0 + REVISIT_M and step_m.max() * 30.0 < 0.8


def test_a_layout_is_named_and_a_house_folder_says_which(tmp_path):
    assert house_layout("hall") is LAYOUTS["hall"] and house_scene("hall").layout.name == "hall"
    with pytest.raises(ValueError, match="unknown house layout 'attic'.*ring"):
        house_layout("attic")
    assert layout_of_folder(tmp_path) == "ring"  # a folder from before there were layouts
    (tmp_path / HOUSE_INFO_FILE).write_text('{"layout": "hall", "seed": 2, "reverse": false, "frames": 1800}')
    assert layout_of_folder(tmp_path) == "hall"
    assert not np.allclose(house_walk(layout="hall")[0], house_walk()[0])
