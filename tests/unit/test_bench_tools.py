"""Pure functions of tools/bench.py, vkfusion/eval/scene_volume.py and tools/memory_soak.py (no Open3D run)."""
from __future__ import annotations

import importlib.util
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from data_paths import REPO_ROOT

TOOLS = REPO_ROOT / "tools"
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))

_OPEN3D_BEFORE = "open3d" in sys.modules
import bench  # noqa: E402
import memory_soak  # noqa: E402
from vkfusion.eval import scene_volume  # noqa: E402


def test_tools_import_without_open3d():
    import bench_open3d  # imports Open3D only inside run_open3d

    assert _OPEN3D_BEFORE or "open3d" not in sys.modules

    assert bench_open3d.DEFAULTS["voxel_size"] == 0.0058 and bench_open3d.DEFAULTS["block_count"] == 40000


def test_cpu_model():
    text = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) Gold 6338\nflags\t: fpu\n"
    assert bench.cpu_model(text) == "Intel(R) Xeon(R) Gold 6338"
    assert bench.cpu_model("") == "unknown"


def test_spread_and_stage_means():
    s = bench.spread([3.0, 1.0, 2.0])
    assert (s["median"], s["min"], s["max"]) == (2.0, 1.0, 3.0)
    means = bench.stage_means([{"measure": 2.0}, {"measure": 4.0, "icp": 3.0}])
    assert means == {"icp": 3.0, "measure": 3.0}


def _round(vk_fps, o3_fps, ate_vk=0.01, ate_o3=0.02):
    vk = {"fps": vk_fps, "peak_rss_mib": 300.0, "ate_rmse_m": ate_vk, "tracked": 60, "frames": 60,
          "stage_ms": {"icp": 50.0, "raycast": 100.0}}
    o3 = {"fps": o3_fps, "peak_rss_mib": 2000.0, "ate_rmse_m": ate_o3, "tracked": 60, "frames": 60}
    return {"vkfusion": vk, "open3d": o3}


def test_summarize_ratio_spread():
    summary = bench.summarize([_round(4.0, 2.0), _round(6.0, 2.0), _round(5.0, 2.0)])
    ratio = summary["fps_ratio"]
    assert ratio["min"] == pytest.approx(2.0) and ratio["max"] == pytest.approx(3.0)
    assert ratio["median"] == pytest.approx(2.5)
    assert summary["vkfusion"]["fps"]["median"] == 5.0
    assert summary["vkfusion"]["stage_ms"] == {"icp": 50.0, "raycast": 100.0}


def test_format_table():
    summary = bench.summarize([_round(4.0, 2.0), _round(6.0, 2.0)])
    info = {"sequence": "kitchen", "width": 640, "height": 480, "cpu_model": "CPU X", "cpu_count": 2,
            "vulkan_device": "llvmpipe", "open3d_version": "0.19.0"}
    md = bench.format_table(summary, info)
    assert "| frames per second (PNG decoding included) | 5.00 (4.00–6.00) | 2.00 (2.00–2.00) |" in md
    assert "| ATE RMSE (cm) | 1.00 (1.00–1.00) | 2.00 (2.00–2.00) |" in md
    assert "**2.50** (min–max 2.00–3.00)" in md
    assert "| raycast | 100.00 |" in md and "| sum | 150.00 |" in md
    assert "CPU X, 2 cores" in md and "Open3D 0.19.0" in md
    single = bench.format_table(bench.summarize([_round(4.0, 2.0, ate_vk=None)]), info)
    assert "| 4.00 | 2.00 |" in single and "| ATE RMSE (cm) | n/a | 2.00 |" in single


def test_ate_rmse_index_matched():
    rng = np.random.default_rng(0)
    gt = []
    for i in range(10):
        T = np.eye(4)
        T[:3, 3] = [0.1 * i, 0.02 * i * i, rng.normal()]
        gt.append(T)
    # the same trajectory in another world frame: zero error after SE(3) alignment
    W = np.eye(4)
    W[:3, :3] = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    W[:3, 3] = [1.0, 2.0, 3.0]
    est = np.stack([W @ T for T in gt])
    assert bench.ate_rmse(gt, est) == pytest.approx(0.0, abs=1e-9)
    assert bench.ate_rmse([None] * 10, est) is None
    with pytest.raises(ValueError):
        bench.ate_rmse(gt[:5], est)


def test_fit_volume_cubic_centred():
    fit = scene_volume.fit_volume([-1.0, -0.5, 0.5], [1.0, 0.5, 2.5], voxel_size_m=0.01, margin_m=0.1)
    assert fit.resolution == (220, 120, 220)
    assert fit.margin_m == 0.1 and fit.one_slab
    centre = np.array(fit.origin_m) + np.array(fit.size_m) / 2
    assert np.allclose(centre, [0.0, 0.0, 1.5])


def test_room_volume_covers_the_synthetic_room_in_the_first_camera():
    from vkfusion.se3 import inverse
    from vkfusion.synthetic.sequence import SyntheticSequence

    seq = SyntheticSequence(n_frames=2, width=8, height=6)
    config = scene_volume.room_volume_in_first_camera(seq, resolution=64, margin_m=0.1)
    lo, hi = seq.scene.bounds_m
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    in_cam0 = (inverse(seq.T_scene_cam0) @ corners.T).T[:, :3]
    box_lo = np.array(config.origin_m())
    box_hi = box_lo + np.array(config.volume_size_m)
    assert config.map == "dense" and config.volume_resolution == (64, 64, 64)
    assert np.all(in_cam0 >= box_lo + 0.1 - 1e-9) and np.all(in_cam0 <= box_hi - 0.1 + 1e-9)


def test_fit_volume_trims_margin_to_one_slab():
    # 4.4 x 2.2 x 3.4 m at 1 cm with a 10 cm margin = 4.6e7 voxels > 2^25; the bare box is 3.3e7
    lo, hi = np.zeros(3), np.array([4.4, 2.2, 3.4])
    fit = scene_volume.fit_volume(lo, hi, 0.01, 0.1)
    assert fit.voxels <= 2 ** 25 and fit.margin_m < 0.1
    # too big even without a margin: full margin kept, several slabs
    big = scene_volume.fit_volume(np.zeros(3), np.array([5.0, 3.0, 3.0]), 0.01, 0.1)
    assert big.margin_m == 0.1 and not big.one_slab and big.resolution == (520, 320, 320)
    with pytest.raises(ValueError, match="512"):
        scene_volume.fit_volume(np.zeros(3), np.array([6.0, 6.0, 6.0]), 0.01)


def test_percentile_box_and_first_camera_points():
    k = SimpleNamespace(fx=100.0, fy=100.0, cx=1.5, cy=1.5)
    depth = np.full((4, 4), 2.0, np.float32)
    depth[0, 0] = 0.0
    T1 = np.eye(4)
    T1[:3, 3] = [0.5, 0.0, 0.0]
    frames = [SimpleNamespace(index=0, depth_m=depth, T_world_cam_gt=np.eye(4) * 1.0),
              SimpleNamespace(index=1, depth_m=depth, T_world_cam_gt=T1)]
    pts = scene_volume.first_camera_points(frames, k, depth_max_m=3.0, step=1)
    assert pts.shape == (30, 3) and np.allclose(pts[:, 2], 2.0)
    assert pts[:, 0].max() == pytest.approx(0.5 + 1.5 * 2.0 / 100.0)
    lo, hi = scene_volume.percentile_box(pts, (0.0, 100.0))
    assert lo[2] == hi[2] == pytest.approx(2.0)
    with pytest.raises(ValueError, match="no valid depth"):
        scene_volume.first_camera_points(frames, k, depth_max_m=1.0, step=1)
    with pytest.raises(ValueError):
        scene_volume.percentile_box(np.zeros((0, 3)))


def test_ping_pong_is_continuous():
    seq = [memory_soak.ping_pong(k, 4) for k in range(10)]
    assert seq == [0, 1, 2, 3, 2, 1, 0, 1, 2, 3]
    assert all(abs(a - b) == 1 for a, b in zip(seq, seq[1:]))
    assert memory_soak.ping_pong(5, 1) == 0


def test_soak_verdict():
    mib = 1024 * 1024
    samples = [{"frame": f, "rss_bytes": (300 + f // 100) * mib, "device_bytes": 7 * mib} for f in range(0, 2001, 50)]
    ok, text = memory_soak.verdict(samples, 100, 20.0)
    assert ok and "+19.00 MiB" in text and "constant" in text
    samples[-1]["device_bytes"] += 4096
    assert not memory_soak.verdict(samples, 100, 20.0)[0]
    assert memory_soak.vm_rss_bytes("Name:\tpython\nVmRSS:\t  1234 kB\n") == 1234 * 1024


@pytest.mark.skipif(importlib.util.find_spec("open3d") is None, reason="open3d not installed (pip install .[bench])")
def test_open3d_api_present():
    import open3d as o3d

    model = o3d.t.pipelines.slam.Model
    for name in ("track_frame_to_model", "update_frame_pose", "integrate", "synthesize_model_frame"):
        assert hasattr(model, name)


def _pose(rx: float, ry: float, t) -> np.ndarray:
    from vkfusion.se3 import exp_so3

    T = np.eye(4)
    T[:3, :3], T[:3, 3] = exp_so3([rx, ry, 0.0]), t
    return T


def test_trajectory_alignment_maps_engine_world_to_first_camera():
    """Engine poses are the true ones relative to the first camera, seen in a frame rotated and
    shifted by D: the alignment undoes D (1e-9 m)."""
    world_offset = _pose(0.3, -0.2, [1.0, 2.0, 0.5])
    gt = [world_offset @ _pose(0.1 * i, 0.05 * i, [0.2 * i, 0.03 * i * i, -0.1 * i]) for i in range(6)]
    D = _pose(0.0, 0.4, [0.3, -0.1, 0.2])
    relative = [np.linalg.inv(gt[0]) @ T for T in gt]
    engine = np.stack([D @ T for T in relative])
    T_align = bench.trajectory_alignment(gt, engine)
    for T, R in zip(engine, relative):
        np.testing.assert_allclose((T_align @ T)[:3, 3], R[:3, 3], atol=1e-9)


def test_observed_surface_keeps_what_a_frame_measured():
    """A 2 m x 2 m wall 2 m ahead, one frame whose depth sees only its left half: the observed samples
    are the left half (x <= 0 within a sample), every 10th frame only."""
    import trimesh

    from vkfusion.camera import Intrinsics
    from vkfusion.frame import Frame

    wall = trimesh.Trimesh([[-1, -1, 2], [1, -1, 2], [1, 1, 2], [-1, 1, 2]], [[0, 1, 2], [0, 2, 3]])
    k = Intrinsics(64, 48, 20.0, 20.0, 31.5, 23.5)
    depth = np.full((48, 64), 2.0, np.float32)
    depth[:, 32:] = 0.0
    frames = [Frame(i, i / 30.0, depth if i == 0 else np.full_like(depth, 2.0), None, np.eye(4)) for i in range(5)]
    loader = type("L", (), {"intrinsics": k, "__iter__": lambda self: iter(frames)})()
    seen = bench.observed_surface(wall, loader, depth_max_m=4.0, spacing_m=0.05)
    assert len(seen) > 100 and np.all(seen[:, 0] <= 0.05)
    assert len(bench.observed_surface(wall, loader, depth_max_m=1.9, spacing_m=0.05)) == 0


def test_peak_rss_reads_vm_hwm():
    import bench_open3d

    status = "Name:\tpython\nVmPeak:\t 900000 kB\nVmHWM:\t  524288 kB\nVmRSS:\t  100000 kB\n"
    assert bench_open3d.peak_rss_mib(status) == 512.0
    assert bench_open3d.peak_rss_mib() > 10.0  # this process
