"""Trajectory read/write round trips, auto-detection and interpolation."""
from __future__ import annotations

import numpy as np
import pytest
from data_paths import dataset
from fake_data import poses

from vkfusion.io.trajectory import frame_time_s, interpolate_poses, pose_from_tq, read_trajectory, tq_from_pose, \
    write_trajectory


@pytest.mark.parametrize("fmt, name", [("tum", "t.txt"), ("log", "t.log"), ("matrix", "m.txt"),
                                       ("folder", "poses")])
def test_round_trip(tmp_path, fmt, name):
    P = poses(5)
    stamps = frame_time_s(np.arange(5) + (fmt != "matrix") * 3) if fmt != "tum" else 10.0 + np.arange(5) / 30
    write_trajectory(tmp_path / name, stamps, P, fmt=fmt)
    t, Q = read_trajectory(tmp_path / name)
    np.testing.assert_allclose(t, stamps, atol=1e-6)
    np.testing.assert_allclose(Q, P, atol=1e-8)


def test_quaternion_conversions():
    T = pose_from_tq([1, 2, 3], [0.1, 0.2, 0.3, 0.9])
    xyz, q = tq_from_pose(T)
    np.testing.assert_allclose(pose_from_tq(xyz, q), T, atol=1e-12)
    assert q[3] >= 0 and np.isclose(np.linalg.norm(q), 1)


def test_interpolation_linear_and_slerp_and_outside():
    P = poses(2)
    out = interpolate_poses(np.array([0.0, 1.0]), P, [-0.1, 0.0, 0.5, 1.0, 1.1])
    assert out[0] is None and out[-1] is None
    np.testing.assert_allclose(out[1], P[0], atol=1e-12)
    np.testing.assert_allclose(out[2][:3, 3], (P[0, :3, 3] + P[1, :3, 3]) / 2)
    half = pose_from_tq([0, 0, 0], [0, np.sin(0.0125), 0, np.cos(0.0125)])[:3, :3]
    np.testing.assert_allclose(out[2][:3, :3], half, atol=1e-12)


@pytest.mark.realdata
@pytest.mark.parametrize("name, n", [("tum-fr3-long-office-household-16", 8710), ("7scenes-redkitchen", 1000),
                                     ("redwood-livingroom1-5", 5), ("icl-nuim-livingroom-5", 5),
                                     ("replica-office0-4", 2000)])
def test_real_dataset_folders(name, n):
    t, P = read_trajectory(dataset(name))
    assert len(t) == len(P) == n and P.shape[1:] == (4, 4)
