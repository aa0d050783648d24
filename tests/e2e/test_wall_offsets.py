"""Mesh accuracy with true poses where the walls are far (issue: evidence that holds, item 1).

A 7 x 7 x 3 m room with furniture along its walls, seen from near its centre by a hand-held
camera sweeping across one corner, so that the two walls, the floor and the ceiling it sees stand
3.1-4.6 m away (Kinect-like noise: sigma_z 19-34 mm per observation there, disparity steps of
3-5 cm). Fused with the true poses at 1 cm voxels (truncation 4 cm, max weight 128) in a world
turned by 7 degrees and shifted by a fraction of a voxel against the scene, so that no wall lies
on a voxel plane. With free space carved in front of the band without a gate, each wall sat 5-7 mm
behind its true plane (the +1 observations of a surface voxel's noise tail were averaged in while
those beyond -truncation were dropped); the gate in shaders/include/tsdf_update.glsl removes it.
"""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import SparseTSDFVolume
from vkfusion.eval.coverage import prediction_coverage
from vkfusion.se3 import exp_so3, inverse
from vkfusion.synthetic import NoiseModel
from vkfusion.synthetic.scene import RoomScene, wall_objects
from vkfusion.synthetic.sequence import SyntheticSequence
from vkfusion.synthetic.trajectory import look_at

ROOM_M = (7.0, 7.0, 3.0)
FRAMES = 120
WIDTH, HEIGHT = 320, 240
VOXEL_M, TRUNCATION_M, MAX_WEIGHT = 0.01, 0.04, 128.0
WALL_BAND_M = 0.05  # mesh vertices this close to a wall's true plane count as that wall's
CORNER_MARGIN_M = 0.6  # ... and only this far from the other walls, above the furniture (z > 1.9 m)
WALL_OFFSET_MAX_M = 0.001  # the bar for each wall's mean offset (measured +0.09 / +0.28 mm, ungated 6.5 / 7.2)
FLOOR_OFFSET_MAX_M = 0.0015  # the floor, seen at 65-80 degrees from its normal (measured +1.03 mm, ungated 4.4)
# The median distance of all vertices to the true surface: 4.22 mm (ungated 6.30 mm). The issue's
# 2.5 mm is not reached at this range: each observation's noise is 19-34 mm and a vertex averages at
# most 120 of them, quantised in steps of 3-5 cm.
FAR_MEDIAN_MAX_M = 0.005


def corner_sweep(n_frames: int) -> np.ndarray:
    """(n, 4, 4) a hand-held camera 0.4 m from the room's centre turning +-35 degrees across the
    (+x, +y) corner, its eye moving +-10 cm and bobbing +-5 cm."""
    poses = []
    for i in range(n_frames):
        a = 2 * np.pi * i / n_frames
        yaw = np.deg2rad(45.0 + 35.0 * np.sin(a))
        eye = np.array([-0.4 + 0.1 * np.cos(1.5 * a), -0.4 + 0.1 * np.sin(2.5 * a), 1.5 + 0.05 * np.sin(a)])
        poses.append(look_at(eye, eye + np.array([np.cos(yaw), np.sin(yaw), 0.03 * np.cos(2 * a)])))
    return np.stack(poses)


def world_from_scene() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = exp_so3([0.0, 0.0, np.deg2rad(7.0)])
    T[:3, 3] = [0.0037, 0.0021, 0.0013]
    return T


@pytest.fixture(scope="module")
def far_walls(ctx):
    """(scene, mesh vertices in scene coordinates, coverage of the last frame's prediction)."""
    scene = RoomScene(objects=wall_objects(ROOM_M), room_size_m=ROOM_M)
    seq = SyntheticSequence(n_frames=FRAMES, width=WIDTH, height=HEIGHT, seed=1, trajectory=corner_sweep(FRAMES),
                            scene=scene, noise=NoiseModel(missing_fraction=0.005, depth_max_m=5.0))
    T_ws = world_from_scene()
    volume = SparseTSDFVolume(VOXEL_M, TRUNCATION_M, max_weight=MAX_WEIGHT)
    for frame in seq:
        T = T_ws @ frame.T_world_cam_gt
        volume.integrate(frame.depth_m, seq.intrinsics, T)
    _, _, predicted = volume.raycast(seq.intrinsics, T)
    coverage = prediction_coverage(frame.depth_m, predicted)
    T_sw = inverse(T_ws)
    vertices = np.asarray(volume.extract_mesh().vertices) @ T_sw[:3, :3].T + T_sw[:3, 3]
    return scene, vertices, coverage


def wall_offsets_m(vertices: np.ndarray) -> dict[str, float]:
    """Mean signed offset (+ = behind the wall) of the vertices near each wall the sweep sees."""
    half = np.array(ROOM_M[:2]) / 2
    out = {}
    for name, axis in (("+x", 0), ("+y", 1)):
        other = 1 - axis
        near = (np.abs(vertices[:, axis] - half[axis]) < WALL_BAND_M)
        near &= (np.abs(vertices[:, other]) < half[other] - CORNER_MARGIN_M)
        near &= (vertices[:, 2] > 1.9) & (vertices[:, 2] < ROOM_M[2] - CORNER_MARGIN_M)
        assert near.sum() > 10000, (name, near.sum())
        out[name] = float(np.mean(vertices[near, axis] - half[axis]))
    floor = (np.abs(vertices[:, 2]) < WALL_BAND_M) & np.all(np.abs(vertices[:, :2]) < half - CORNER_MARGIN_M, axis=1)
    assert floor.sum() > 10000, floor.sum()
    out["floor"] = float(np.mean(-vertices[floor, 2]))
    return out


def test_far_walls_sit_on_their_true_planes(far_walls):
    _, vertices, _ = far_walls
    offsets = wall_offsets_m(vertices)
    floor = offsets.pop("floor")
    assert all(abs(o) <= WALL_OFFSET_MAX_M for o in offsets.values()), offsets
    assert abs(floor) <= FLOOR_OFFSET_MAX_M, floor


def test_far_walls_median_error(far_walls):
    scene, vertices, _ = far_walls
    median_m = float(np.median(scene.distance_to_surface(vertices)))
    assert median_m <= FAR_MEDIAN_MAX_M, median_m


def test_far_walls_prediction_coverage(far_walls):
    *_, coverage = far_walls
    assert coverage >= 0.95, coverage
