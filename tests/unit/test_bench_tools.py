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
    assert bench_open3d.DEFAULTS["surface_weight_thr"] == 3.0 == bench.WEIGHT_THRESHOLD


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


def _full_round(vk_fps, o3_fps):
    """A round as the children now report it: phases, memory, mesh size."""
    import bench_open3d

    r = _round(vk_fps, o3_fps)
    r["vkfusion"].update({"fusion_fps": 2 * vk_fps, "startup_s": 0.5, "mesh_s": 1.5, "mesh_vertices": 1000,
                          "memory": bench.vkfusion_memory({"map": "sparse", "allocated_blocks": 4096,
                                                           "map_memory_bytes": 80 * 2**20}, 8192, color=True)})
    r["open3d"].update({"fusion_fps": 2 * o3_fps, "startup_s": 2.0, "mesh_s": 1.0, "mesh_vertices": 900,
                        "memory": bench_open3d.block_memory(1000, 40000, 49152)})
    return r


def test_summarize_ratio_spread():
    summary = bench.summarize([_round(4.0, 2.0), _round(6.0, 2.0), _round(5.0, 2.0)])
    ratio = summary["fps_ratio"]
    assert ratio["min"] == pytest.approx(2.0) and ratio["max"] == pytest.approx(3.0)
    assert ratio["median"] == pytest.approx(2.5)
    assert summary["vkfusion"]["fps"]["median"] == 5.0
    assert summary["vkfusion"]["stage_ms"] == {"icp": 50.0, "raycast": 100.0}
    assert summary["fusion_fps_ratio"] is None and summary["vkfusion"]["map_used_mib"] is None


def test_summarize_phases_and_memory():
    summary = bench.summarize([_full_round(4.0, 2.0), _full_round(6.0, 2.0)])
    vk, o3 = summary["vkfusion"], summary["open3d"]
    assert summary["fusion_fps_ratio"]["median"] == pytest.approx(2.5)
    assert vk["fusion_fps"]["median"] == 10.0 and o3["startup_s"]["median"] == 2.0
    assert vk["map_used_mib"]["median"] == 16.0 and vk["map_capacity_mib"]["median"] == 32.0
    assert vk["map_held_mib"]["median"] == 80.0 and vk["blocks_used"]["median"] == 4096
    assert o3["map_capacity_mib"]["median"] == pytest.approx(1875.0)
    assert o3["rss_less_unused_mib"]["median"] == pytest.approx(2000.0 - 39000 * 48 / 1024)
    assert vk["rss_less_unused_mib"]["median"] == pytest.approx(300.0 - 16.0)


def test_format_table():
    summary = bench.summarize([_round(4.0, 2.0), _round(6.0, 2.0)])
    info = {"sequence": "kitchen", "width": 640, "height": 480, "cpu_model": "CPU X", "cpu_count": 2,
            "vulkan_device": "llvmpipe", "open3d_version": "0.19.0"}
    md = bench.format_table(summary, info)
    assert ("| frames per second: start-up, frames (image decoding included) and mesh extraction "
            "| 5.00 (4.00–6.00) | 2.00 |") in md
    assert "| ATE RMSE (cm) | 1.00 | 2.00 |" in md
    assert "**2.50** (min–max 2.00–3.00) / n/a" in md
    assert "| raycast | 100.00 |" in md and "| sum | 150.00 |" in md
    assert "CPU X, 2 cores" in md and "Open3D 0.19.0" in md
    single = bench.format_table(bench.summarize([_round(4.0, 2.0, ate_vk=None)]), info)
    assert "| 4.00 | 2.00 |" in single and "| ATE RMSE (cm) | n/a | 2.00 |" in single


def test_format_table_memory_timing_and_settings_rows():
    info = {"sequence": "kitchen", "width": 640, "height": 480, "vkfusion_commit": "abc1234",
            "color": "integrated by both", "vkfusion_block": "8³, 4 KiB each", "open3d_block": "16³, 48 KiB each",
            "settings": bench.settings_rows({"voxel_size_m": 3 / 512, "truncation_m": 0.025, "depth_max_m": 4.0,
                                             "color": True}, 3.5, {"voxel_size": 3 / 512,
                                                                    "trunc_voxel_multiplier": 0.025 * 512 / 3,
                                                                    "depth_max": 4.0}, 300, True)}
    md = bench.format_table(bench.summarize([_full_round(4.0, 2.0), _full_round(6.0, 2.0)]), info)
    assert "vkfusion abc1234" in md
    assert "| frames per second: the frame loop alone | 10.00 (8.00–12.00) | 4.00 |" in md
    assert "| start-up / mesh extraction (s) | 0.50 / 1.50 | 2.00 / 1.00 |" in md
    assert "**2.50** (min–max 2.00–3.00) / **2.50** (min–max 2.00–3.00)" in md
    assert "| map: blocks in use of the pool's capacity | 4096 of 8192 (8³, 4 KiB each) | 1000 of 40000 (16³" in md
    assert "| map: voxel memory in use / pool capacity (MiB) | 16 / 32 | 47 / 1875 |" in md
    assert "| map: every buffer held (MiB) | 80 | 1875 |" in md
    assert "| mesh vertices | 1000 | 900 |" in md
    assert "| voxel, truncation | 5.86 mm, 4.27 voxels (2.5 cm) | 5.86 mm, 4.27 voxels (2.5 cm) |" in md
    assert "| frames | 300 | 300 |" in md
    assert ("| mesh weight threshold | min_weight 3.5: cells with a corner weight ≤ 3 skipped | "
            "weight_threshold 3: cells with a corner weight ≤ 3 skipped |") in md
    assert "| colour: integrated by both | the data's colour images, decoded in the timed loop" in md
    assert "| depth range | 0.2–4 m" in md and "raycast 0.1–4 m" in md
    assert "40000 preallocated" in md


def test_settings_rows_depth_only_and_dense():
    rows = bench.settings_rows({"map": "dense", "voxel_size_m": 0.01, "color": False}, 0.5, {"voxel_size": 0.01},
                               20, False, {"volume_resolution": [384, 384, 384]})
    assert rows["color"] == ("FusionConfig color=False", "a 0x0 colour image (the grid keeps its colour channel)")
    assert rows["map"][0] == "dense 384×384×384 box"
    assert rows["weight_threshold"][1].startswith("weight_threshold 3:")  # Open3D's default


def _observation_weights(counts: int, max_weight: float) -> np.ndarray:
    """The unorm16 weight a vkfusion voxel stores after 0..counts observations of weight 1
    (tsdf_update: read, add 1, cap, pack), by the packing of vkfusion.voxel_grid."""
    from vkfusion.voxel_grid import pack_voxels, unpack_voxels

    packed = [pack_voxels(np.zeros(1), np.zeros(1), max_weight)]
    for _ in range(counts):
        _, w = unpack_voxels(packed[-1], max_weight)
        packed.append(pack_voxels(np.zeros(1), np.minimum(w + np.float32(1.0), max_weight), max_weight))
    return np.concatenate(packed) >> 16


@pytest.mark.parametrize("threshold", [0.0, 1.0, 2.5, 3.0, 3.7, 10.0])
def test_vkfusion_min_weight_skips_what_open3d_skips(threshold):
    """Open3D skips a corner of weight <= threshold (weights count observations); vkfusion keeps a
    corner whose unorm16 weight exceeds min_weight_raw(min_weight): the same corners for every count."""
    from vkfusion.reference.marching_cubes import min_weight_raw

    max_weight = 128.0
    raw = _observation_weights(40, max_weight)
    counts = np.arange(len(raw))
    min_weight = bench.vkfusion_min_weight(threshold, max_weight)
    np.testing.assert_array_equal(raw > min_weight_raw(min_weight, max_weight), counts > threshold)
    if threshold == 3.0:  # the threshold itself would keep weight 3, which Open3D skips
        assert (raw > min_weight_raw(threshold, max_weight))[3]


def test_vkfusion_min_weight_rejects():
    with pytest.raises(ValueError):
        bench.vkfusion_min_weight(-1.0, 128.0)
    with pytest.raises(ValueError):
        bench.vkfusion_min_weight(float("nan"), 128.0)
    with pytest.raises(ValueError):
        bench.vkfusion_min_weight(128.0, 128.0)
    assert bench.vkfusion_min_weight(3.0, 128.0) == 3.5


def test_block_memory_use_and_capacity_apart():
    import bench_open3d

    assert bench_open3d.block_bytes(16**3, [4, 2, 6]) == 49152  # Open3D slam: tsdf f32, weight u16, colour 3 x u16
    m = bench_open3d.block_memory(1000, 40000, 49152, 40000 * (49152 + 12), 4096)
    assert m["used_bytes"] == 1000 * 49152 and m["capacity_bytes"] == 40000 * 49152
    assert m["held_bytes"] == 40000 * 49164 and m["blocks_used"] == 1000
    assert bench_open3d.block_memory(1, 2, 10)["held_bytes"] == 20
    dense = bench_open3d.block_memory(None, None, None, 5000)
    assert dense["used_bytes"] == dense["capacity_bytes"] == 5000 and dense["blocks_used"] is None
    with pytest.raises(ValueError):
        bench_open3d.block_memory(3, 2, 10)
    with pytest.raises(ValueError):
        bench_open3d.block_memory(None, None, None)
    with pytest.raises(ValueError):
        bench_open3d.block_bytes(0, [4])


def test_vkfusion_memory():
    summary = {"map": "sparse", "allocated_blocks": 100, "map_memory_bytes": 10**7}
    colour = bench.vkfusion_memory(summary, 8192, color=True)
    assert colour["block_bytes"] == 4096 and colour["used_bytes"] == 409600
    assert colour["capacity_bytes"] == 8192 * 4096 and colour["held_bytes"] == 10**7
    assert bench.vkfusion_memory(summary, 8192, color=False)["block_bytes"] == 2048
    dense = bench.vkfusion_memory({"map": "dense", "map_memory_bytes": 2**27}, None, color=False)
    assert dense["used_bytes"] == dense["capacity_bytes"] == 2**27
    r = bench.round_figures({"peak_rss_mib": 100.0, "memory": colour})
    assert r["rss_less_unused_mib"] == pytest.approx(100.0 - (8192 - 100) * 4096 / 2**20)
    assert bench.round_figures({"fps": 1.0}) == {"fps": 1.0}


def test_open_sequence_colour_files(tmp_path):
    """A 7-Scenes folder: colour files beside the depth files, png or jpg; a missing one stops the bench."""
    from PIL import Image

    np.savetxt(tmp_path / "camera-intrinsics.txt", [[10.0, 0, 4], [0, 10.0, 3], [0, 0, 1]])
    for i, ext in enumerate(("png", "jpg", "png")):
        Image.fromarray(np.full((6, 8), 1000, np.uint16)).save(tmp_path / f"frame-{i:06d}.depth.png")
        Image.fromarray(np.zeros((6, 8, 3), np.uint8)).save(tmp_path / f"frame-{i:06d}.color.{ext}")
    loader, depth, colour = bench.open_sequence(str(tmp_path), None, color=True)
    assert [p.rsplit("/", 1)[1] for p in colour] == ["frame-000000.color.png", "frame-000001.color.jpg",
                                                     "frame-000002.color.png"]
    assert len(depth) == 3 and next(iter(loader)).color.shape == (6, 8, 3)
    assert bench.open_sequence(str(tmp_path), 2, color=False)[2] is None
    (tmp_path / "frame-000002.color.png").unlink()
    with pytest.raises(SystemExit, match="no colour image"):
        bench.open_sequence(str(tmp_path), None, color=True)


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


NO_OPEN3D = importlib.util.find_spec("open3d") is None


@pytest.mark.skipif(NO_OPEN3D, reason="open3d not installed (pip install .[bench])")
def test_open3d_api_present():
    import re

    import open3d as o3d

    model = o3d.t.pipelines.slam.Model
    for name in ("track_frame_to_model", "update_frame_pose", "integrate", "synthesize_model_frame",
                 "extract_trianglemesh"):
        assert hasattr(model, name)
    # the bench's weight threshold is Open3D's own default
    assert re.search(r"weight_threshold[^,)]*=\s*3(\.0)?\b", model.extract_trianglemesh.__doc__)


@pytest.mark.skipif(NO_OPEN3D, reason="open3d not installed (pip install .[bench])")
def test_open3d_colour_and_memory():
    """Open3D's slam model cannot integrate a frame without a colour image; a 0x0 one integrates depth
    only; a real one writes colour. open3d_memory counts active blocks apart from the capacity."""
    import open3d as o3d
    import open3d.core as o3c

    import bench_open3d

    device = o3c.Device("CPU:0")
    K = o3c.Tensor(np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]]))
    depth = o3d.t.geometry.Image(o3c.Tensor(np.full((48, 64), 1000, np.uint16)))

    def integrate(color):
        model = o3d.t.pipelines.slam.Model(0.02, 16, 64, o3c.Tensor(np.eye(4)), device)
        frame = o3d.t.pipelines.slam.Frame(48, 64, K, device)
        frame.set_data_from_image("depth", depth)
        if color is not None:
            frame.set_data_from_image("color", color)
        model.update_frame_pose(0, o3c.Tensor(np.eye(4)))
        model.integrate(frame, 1000.0, 3.0, 4.0)
        grid = model.voxel_grid
        active = grid.hashmap().active_buf_indices().numpy()
        return grid, grid.attribute("color").numpy()[active].max()

    with pytest.raises(RuntimeError):
        integrate(None)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    try:
        grid, colour = integrate(o3d.t.geometry.Image(o3c.Tensor(np.zeros((0, 0, 3), np.uint8))))
        assert colour == 0
        assert integrate(o3d.t.geometry.Image(o3c.Tensor(np.full((48, 64, 3), 200, np.uint8))))[1] > 0
    finally:
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Warning)
    memory = bench_open3d.open3d_memory(grid)
    assert memory["block_bytes"] == 16**3 * 12 and memory["voxels_per_block"] == 16**3
    assert memory["blocks_capacity"] == grid.hashmap().capacity() >= 64
    assert 0 < memory["blocks_used"] == grid.hashmap().size() < memory["blocks_capacity"]
    assert memory["held_bytes"] == memory["blocks_capacity"] * (16**3 * 12 + 12)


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


def test_trajectory_alignment_fixes_the_rotation_about_a_straight_path():
    """A camera moving along a straight line (x axis): positions alone leave the rotation about the
    line free, the points ahead of the cameras fix it; the engine's world turned 0.4 rad about x is
    undone for whole poses, not only positions."""
    from vkfusion.eval.metrics import umeyama_se3

    gt = [_pose(0.02 * i, -0.01 * i, [0.1 * i, 0.0, 0.0]) for i in range(8)]
    D = _pose(0.0, 0.0, [0.0, 0.2, 0.1])
    D[:3, :3] = _pose(0.4, 0.0, [0, 0, 0])[:3, :3]  # rotation about x, the path's direction
    engine = np.stack([D @ T for T in gt])
    T_align = bench.trajectory_alignment(gt, engine)
    for T, R in zip(engine, gt):
        np.testing.assert_allclose(T_align @ T, R, atol=1e-9)
    positions_only = umeyama_se3(engine[:, :3, 3], np.stack([T[:3, 3] for T in gt]))
    assert not np.allclose(positions_only[:3, :3], T_align[:3, :3], atol=1e-3)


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
