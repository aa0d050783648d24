"""RealSenseLoader on a recording made from a pyrealsense2 software_device (no hardware)."""
from __future__ import annotations

import time

import numpy as np
import pytest

from vkfusion import loaders
from vkfusion.loaders import RealSenseLoader

rs = pytest.importorskip("pyrealsense2", reason="pyrealsense2 (optional extra 'realsense') not importable",
                         exc_type=ImportError)
W, H, N = 64, 48, 5


def _intrinsics():
    k = rs.intrinsics()
    k.width, k.height, k.fx, k.fy, k.ppx, k.ppy = W, H, 50.0, 51.0, 31.5, 23.5
    k.model, k.coeffs = rs.distortion.none, [0.0] * 5
    return k


def _stream(sensor, kind, uid, fmt, bpp):
    s = rs.video_stream()
    s.type, s.index, s.uid, s.width, s.height, s.fps, s.bpp, s.fmt = kind, 0, uid, W, H, 30, bpp, fmt
    s.intrinsics = _intrinsics()
    return sensor.add_video_stream(s)


def _push(sensor, profile, pixels, bpp, i):
    f = rs.software_video_frame()
    f.pixels, f.bpp, f.stride, f.timestamp = pixels, bpp, W * bpp, i * 33.3
    f.domain, f.frame_number, f.profile = rs.timestamp_domain.system_time, i, profile.as_video_stream_profile()
    sensor.on_video_frame(f)


def record(path):
    """N frames: depth 1000 + 100 i mm, colour value 10 i; depth and colour share intrinsics."""
    dev = rs.software_device()
    depth_sensor, color_sensor = dev.add_sensor("Depth"), dev.add_sensor("Color")
    depth = _stream(depth_sensor, rs.stream.depth, 0, rs.format.z16, 2)
    color = _stream(color_sensor, rs.stream.color, 1, rs.format.rgb8, 3)
    depth_sensor.add_read_only_option(rs.option.depth_units, 0.001)
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
    depth.register_extrinsics_to(color, identity)
    recorder = rs.recorder(str(path), dev)
    queue = rs.frame_queue(100)
    for sensor, profile in ((depth_sensor, depth), (color_sensor, color)):
        sensor.open(profile)
        sensor.start(queue)
    for i in range(N):
        _push(depth_sensor, depth, np.full((H, W), 1000 + 100 * i, np.uint16), 2, i)
        _push(color_sensor, color, np.full((H, W, 3), 10 * i, np.uint8), 3, i)
        time.sleep(0.05)
    time.sleep(0.5)  # let the recorder write the last frames before the sensors stop
    for sensor in (depth_sensor, color_sensor):
        sensor.stop()
        sensor.close()
    del recorder
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return record(tmp_path_factory.mktemp("rs") / "synthetic.db3")


def test_recording_plays_back_depth_colour_and_intrinsics(recording):
    with loaders.open(recording) as loader:
        assert isinstance(loader, RealSenseLoader)
        assert loader.depth_scale == pytest.approx(1000.0, rel=1e-6)
        k = loader.intrinsics
        assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (W, H, 50.0, 51.0, 31.5, 23.5)
        frames = list(loader)
    # pyrealsense2 playback can drop a frame or two (start-up race before non-real-time mode
    # applies), so frames are identified by their content: depth 1.0 + 0.1 k m, colour 10 k.
    assert len(frames) >= N - 2 and [f.index for f in frames] == list(range(len(frames)))
    seen = []
    for f in frames:
        k = int(f.color[0, 0, 0]) // 10
        valid = f.depth_m[f.depth_m > 0]
        assert valid.size > 0.8 * W * H
        np.testing.assert_allclose(valid, 1.0 + 0.1 * k, atol=1e-5)
        assert f.color.shape == (H, W, 3) and np.all(f.color == 10 * k)
        assert f.timestamp_s == pytest.approx(k * 0.0333, abs=1e-4) and f.T_world_cam_gt is None
        seen.append(k)
    assert seen == sorted(set(seen))


def test_recording_unaligned_with_stride(recording):
    with RealSenseLoader(recording, start=1, stride=2, load_color=False) as loader:
        frames = list(loader)
        with pytest.raises(TypeError):
            len(loader)
    assert 1 <= len(frames) <= 2 and [f.index for f in frames] == [1, 3][:len(frames)]
    for f in frames:
        assert f.color is None
        assert np.min(np.abs(np.unique(f.depth_m).item() - (1.0 + 0.1 * np.arange(N)))) < 1e-5
