"""Scenes that change: what has gone leaves the map (issue: the map at any size, forgetting).

vkfusion.synthetic.changes: a chair-sized box on the floor of the default room for the first half
of a full orbit, gone for the second half; a person-sized box walking across the room in front of
a camera at its end, then standing still. Fused at 1 cm voxels (truncation 4 cm, max weight 128),
with the true poses and with tracking. Before the free-space rule let +1 observations beyond the
band into every voxel in view, the chair stayed whole (12,844 vertices after the first half,
12,921 at the end) and the person left a trail of 399 k vertices.
"""
from __future__ import annotations

import numpy as np
import pytest

from vkfusion import FusionConfig, KinectFusion, SparseTSDFVolume
from vkfusion.synthetic.changes import (PERSON_Y_M, chair, moving_object_sequence, person_at,
                                        removed_object_sequence)
from vkfusion.synthetic.scene import RoomScene

pytestmark = pytest.mark.e2e

REMOVED_FRAMES, MOVING_FRAMES = 240, 160
VOXEL_M = 0.01
ON_SURFACE_M = 0.02  # a vertex this close to an object's surface ...
OFF_ROOM_M = 0.03  # ... and this far from the room without it is that object's
LEFT_MAX = 0.05  # the bar: at most this share of the removed chair's vertices remain (measured 0.7 %)
TRAIL_MAX = 0.05  # a trail of at most this share of the person's own vertices (measured 2.3 %)
MEDIAN_MAX_M = 0.0025  # mesh median distance to the scene as it is at the end (measured 1.1 mm)


def chair_vertices(vertices: np.ndarray) -> int:
    return int(((np.abs(chair().sdf(vertices)) < ON_SURFACE_M) & (RoomScene().sdf(vertices) > OFF_ROOM_M)).sum())


def person_vertices(vertices: np.ndarray) -> tuple[int, int]:
    """(vertices on the person where it stands at the end, vertices where it walked before)."""
    off_room = RoomScene().sdf(vertices) > OFF_ROOM_M
    final = person_at(PERSON_Y_M[1]).sdf(vertices)
    swept = np.min([person_at(y).sdf(vertices) for y in np.linspace(*PERSON_Y_M, 60)], axis=0)
    person = off_room & (np.abs(final) < ON_SURFACE_M)
    trail = off_room & (swept < ON_SURFACE_M) & (final > 0.1)
    return int(person.sum()), int(trail.sum())


def vertices_in_scene(fusion_or_volume, T_scene_world: np.ndarray) -> np.ndarray:
    v = np.asarray(fusion_or_volume.extract_mesh().vertices)
    return v @ T_scene_world[:3, :3].T + T_scene_world[:3, 3]


@pytest.fixture(scope="module")
def removed():
    """(seq, frames) of the removed-chair orbit."""
    seq = removed_object_sequence(REMOVED_FRAMES)
    return seq, list(seq)


def test_a_removed_object_leaves_the_map_with_true_poses(removed):
    seq, frames = removed
    volume = SparseTSDFVolume(VOXEL_M)
    for i, frame in enumerate(frames):
        volume.integrate(frame.depth_m, seq.intrinsics, frame.T_world_cam_gt)
        if i == REMOVED_FRAMES // 2 - 1:
            first_half = chair_vertices(vertices_in_scene(volume, np.eye(4)))
    vertices = vertices_in_scene(volume, np.eye(4))
    left = chair_vertices(vertices)
    assert first_half > 5000, first_half
    assert left <= LEFT_MAX * first_half, (left, first_half)
    median_m = float(np.median(RoomScene().distance_to_surface(vertices)))
    assert median_m <= MEDIAN_MAX_M, median_m


def test_a_removed_object_leaves_the_map_with_tracking(removed):
    seq, frames = removed
    fusion = KinectFusion(seq.intrinsics, FusionConfig())
    for i, frame in enumerate(frames):
        assert fusion.process(frame).tracked, i
        if i == REMOVED_FRAMES // 2 - 1:
            first_half = chair_vertices(vertices_in_scene(fusion, seq.T_scene_cam0))
    left = chair_vertices(vertices_in_scene(fusion, seq.T_scene_cam0))
    assert first_half > 5000, first_half
    assert left <= LEFT_MAX * first_half, (left, first_half)


def test_a_moving_object_leaves_no_trail():
    seq = moving_object_sequence(MOVING_FRAMES)
    volume = SparseTSDFVolume(VOXEL_M)
    for frame in seq:
        volume.integrate(frame.depth_m, seq.intrinsics, frame.T_world_cam_gt)
    person, trail = person_vertices(vertices_in_scene(volume, np.eye(4)))
    assert person > 10000, person  # where it stands now, it is in the map
    assert trail <= TRAIL_MAX * person, (trail, person)
