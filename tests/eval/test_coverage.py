"""vkfusion.eval.coverage: which pixels count and how coverage is computed."""
import numpy as np
import pytest

from vkfusion.eval.coverage import away_from_edges, prediction_coverage


def test_step_edge_and_border_are_left_out_missing_pixels_are_not_edges():
    depth = np.full((20, 30), 1.0, np.float32)
    depth[:, 15:] = 2.0  # a depth step between columns 14 and 15
    depth[10, 5] = 0.0  # an isolated missing pixel
    ok = away_from_edges(depth, radius_px=2)
    assert not ok[:, 13:17].any()  # within 2 px of the step
    assert ok[:, 12].any() and ok[:, 17].any()
    assert not ok[:2].any() and not ok[-2:].any() and not ok[:, :2].any() and not ok[:, -2:].any()
    assert not ok[10, 5] and ok[10, 4] and ok[10, 6] and ok[9, 5]  # neighbours of a hole still count
    assert away_from_edges(np.zeros((4, 4), np.float32)).sum() == 0


def test_coverage_counts_predicted_pixels_among_counted_ones():
    depth = np.full((10, 10), 1.5, np.float32)
    predicted = depth.copy()
    predicted[5, 5] = 0.0  # one counted pixel without a surface
    predicted[0, 0] = 0.0  # a border pixel: not counted
    counted = away_from_edges(depth).sum()
    assert prediction_coverage(depth, predicted) == pytest.approx(1 - 1 / counted)
    assert np.isnan(prediction_coverage(np.zeros((3, 3), np.float32), np.zeros((3, 3), np.float32)))
    with pytest.raises(ValueError, match="shape"):
        prediction_coverage(depth, predicted[:, :-1])


def test_fraction_near_mesh_counts_points_within_tolerance():
    import trimesh

    from vkfusion import Intrinsics
    from vkfusion.eval.mesh_coverage import fraction_near_mesh, frame_points

    plane = trimesh.creation.box((2.0, 2.0, 0.001))  # z = 0 +- 0.5 mm, x, y in -1 .. 1
    points = np.array([[0.0, 0.0, 0.005], [0.5, 0.5, -0.015], [0.2, 0.1, 0.05], [3.0, 0.0, 0.0]])
    assert fraction_near_mesh(points, plane, 0.02) == pytest.approx(0.5)  # two within 2 cm
    assert fraction_near_mesh(points, trimesh.Trimesh(), 0.02) == 0.0
    assert np.isnan(fraction_near_mesh(np.zeros((0, 3)), plane, 0.02))
    intr = Intrinsics(4, 2, 2.0, 2.0, 1.5, 0.5)
    depth = np.array([[1.0, 0.0, 5.0, 1.0], [1.0, 1.0, 1.0, 0.1]], np.float32)
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, -1.0)  # the camera 1 m behind the plane z = 0
    p = frame_points(depth, intr, T, 0.2, 4.0, step=1)
    assert len(p) == 5 and np.allclose(p[:, 2], 0.0)  # out-of-range and invalid pixels left out
    assert fraction_near_mesh(p, plane, 0.01) == 1.0
