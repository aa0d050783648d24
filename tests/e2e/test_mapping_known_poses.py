"""Mapping with known poses: the fused mesh is accurate (issue: mapping stages)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from data_paths import dataset
from mapping_helpers import backprojected_points, covering_volume, fuse_with_ground_truth, save_picture

from vkfusion import SparseTSDFVolume, TSDFVolume
from vkfusion.io.mesh import save_mesh
from vkfusion.loaders import ReplicaLoader, SevenScenesLoader, SyntheticLoader

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("kind", ["sparse", "dense"])
def test_synthetic_room_at_1cm_is_within_3mm(output_dir, kind):
    loader = SyntheticLoader(n_frames=20, width=640, height=480, seed=3)
    scene = loader.sequence.scene
    lo, hi = scene.bounds_m
    voxel = 0.01
    resolution = tuple(int(np.ceil(e / voxel)) + 4 for e in hi - lo)
    volume = (SparseTSDFVolume(voxel, 4 * voxel, color=True) if kind == "sparse" else
              TSDFVolume(resolution, voxel, tuple(lo - 2 * voxel), 4 * voxel, 128.0, color=True))
    frames = list(loader)
    fuse_with_ground_truth(volume, frames, loader.intrinsics)
    mesh = volume.extract_mesh()
    save_mesh(mesh, output_dir / "synthetic_room.ply")
    distance = scene.distance_to_surface(np.asarray(mesh.vertices))
    assert len(mesh.vertices) > 50_000  # 20 views cover a good part of the room
    assert np.median(distance) <= 0.003  # issue: median distance to the true surface <= 3 mm at 1 cm voxels
    (output_dir / "accuracy.txt").write_text(f"median {np.median(distance) * 1000:.2f} mm, "
                                             f"90th percentile {np.percentile(distance, 90) * 1000:.2f} mm\n")


@pytest.mark.realdata
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["sparse", "dense"])
def test_replica_office_at_1cm_is_within_1_5cm(output_dir, kind):
    root = dataset("replica-office0-4")
    loader = ReplicaLoader(root)
    frames = list(loader)
    volume = (SparseTSDFVolume(0.01, 0.04, color=True) if kind == "sparse" else
              covering_volume(backprojected_points(frames, loader.intrinsics), 0.01, color=True))
    fuse_with_ground_truth(volume, frames, loader.intrinsics)
    mesh = volume.extract_mesh()
    save_mesh(mesh, output_dir / "replica_office0.ply")
    reference = trimesh.load(root / "office0_mesh.ply", force="mesh")
    vertices = np.asarray(mesh.vertices)
    _, distance, _ = trimesh.proximity.closest_point(reference, vertices[:: max(1, len(vertices) // 20000)])
    assert np.median(distance) <= 0.015  # issue: <= 1.5 cm (the decimated reference alone is ~1.2 cm off)
    (output_dir / "accuracy.txt").write_text(f"median {np.median(distance) * 100:.2f} cm\n")


@pytest.mark.realdata
@pytest.mark.slow
def test_7scenes_redkitchen_whole_sequence_gives_a_clean_mesh(output_dir):
    """Every 4th of the 1000 frames (the whole path; the suite runs all 1000 once, in test_tracking)
    fused with the reference poses into a box around every 50th frame's points."""
    assert len(SevenScenesLoader(dataset("7scenes-redkitchen"))) == 1000
    loader = SevenScenesLoader(dataset("7scenes-redkitchen"), stride=4)
    sample = list(SevenScenesLoader(dataset("7scenes-redkitchen"), stride=50))
    volume = covering_volume(backprojected_points(sample, loader.intrinsics), 0.01, max_weight=64.0)
    assert max(volume.resolution) <= 512
    fuse_with_ground_truth(volume, loader, loader.intrinsics)
    mesh = volume.extract_mesh()
    save_mesh(mesh, output_dir / "redkitchen.ply")
    first = sample[0].T_world_cam_gt
    centre = np.asarray(volume.origin_m) + np.asarray(volume.resolution) * volume.voxel_size_m / 2
    eye = first[:3, 3] - 0.5 * first[:3, 2] - 0.5 * first[:3, 1]
    image = save_picture(volume, eye, centre, -first[:3, 1], output_dir / "redkitchen.png")
    assert (image.sum(axis=2) > 0).mean() > 0.5  # the model fills most of the picture
    components = mesh.split(only_watertight=False)
    sizes = np.sort([len(c.faces) for c in components])[::-1]
    (output_dir / "components.txt").write_text(f"{len(components)} components, largest {sizes[0] / len(mesh.faces):.3f} "
                                               f"of {len(mesh.faces)} faces\n")
    assert sizes[0] > 0.7 * len(mesh.faces)  # one connected kitchen (measured: 0.77; 0.79 at every 2nd), not fragments
    assert sizes[:10].sum() > 0.85 * len(mesh.faces)  # stray fragments hold little of the surface
