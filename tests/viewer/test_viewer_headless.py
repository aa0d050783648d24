"""`vkfusion view` headless: the model is drawn, it matches the input's shading, modes, keys, CLI."""
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from conftest import MAPS, SIZE, small_config, synthetic_loader
from vkfusion.viewer import build_viewer
from vkfusion.viewer.headless import run_headless


def _lambert_from_depth(depth_m, intr):
    """0.2 + 0.8 max(0, n . l) with normals from the depth's finite differences, headlight l."""
    v, u = np.mgrid[0:intr.height, 0:intr.width]
    P = np.dstack([(u - intr.cx) * depth_m / intr.fx, (v - intr.cy) * depth_m / intr.fy, depth_m])
    n = np.cross(np.gradient(P, axis=1), np.gradient(P, axis=0))
    n /= np.linalg.norm(n, axis=2, keepdims=True) + 1e-12
    n *= -np.sign(np.sum(n * P, axis=2, keepdims=True))
    light = -P / (np.linalg.norm(P, axis=2, keepdims=True) + 1e-12)
    return 0.2 + 0.8 * np.clip(np.sum(n * light, axis=2), 0, 1)


@pytest.fixture(scope="module", params=MAPS)
def viewer_run(tmp_path_factory, request):
    scene = build_viewer(synthetic_loader(6), small_config(request.param), size=SIZE, save_dir=tmp_path_factory.mktemp("save"))
    images = []
    paths = run_headless(scene, tmp_path_factory.mktemp("frames"), on_image=lambda i, rgb: images.append(rgb))
    return scene, images, paths


def _main(scene, rgb):
    x, y, w, h = scene.layout.main
    return rgb[y:y + h, x:x + w]


def test_headless_writes_one_png_per_frame(viewer_run):
    scene, images, paths = viewer_run
    assert len(paths) == len(images) == 6
    with Image.open(paths[-1]) as png:
        assert png.size == scene.window_size


def test_model_view_shows_the_model_and_matches_input_shading(viewer_run):
    scene, images, paths = viewer_run
    main = _main(scene, images[-1]).astype(np.float64).mean(axis=2)
    background = np.abs(main - 255 * np.array([0.08])).squeeze() < 3
    assert 1.0 - background.mean() > 0.6
    depth = scene.worker.latest().frame.depth_m
    expected = _lambert_from_depth(depth.astype(np.float64), scene.intrinsics)
    valid = (depth > 0) & (main > 30)
    r = np.corrcoef(main[valid], expected[valid])[0, 1]
    assert r > 0.5, f"Pearson r = {r:.3f} between the drawn model and the input depth's shading"


@pytest.mark.parametrize("mode", ["normals", "color"])
def test_render_modes_differ(viewer_run, gl, mode):
    from vkfusion.viewer.renderer import Canvas

    scene, images, _ = viewer_run
    ctx, painter = gl
    while scene.state.mode != mode:
        scene.handle("mode")
    scene.worker.run_tasks()
    canvas = Canvas(ctx, *scene.window_size)
    scene.draw(canvas, painter, scene.worker.latest())
    main = _main(scene, canvas.read())
    assert scene.worker.latest().payload["model"][3] == mode
    channel_spread = main.astype(int).max(axis=2) - main.astype(int).min(axis=2)
    assert np.mean(channel_spread > 40) > 0.3, "mode should be coloured, not grey"


def test_free_camera_reset_and_save_keys(viewer_run, gl):
    from vkfusion.viewer.renderer import Canvas

    scene, images, _ = viewer_run
    ctx, painter = gl
    follow_cam = scene.worker.latest().payload["model"][2]
    scene.handle("camera")
    scene.on_drag(40, 10)
    scene.worker.run_tasks()
    free_cam = scene.worker.latest().payload["model"][2]
    assert not np.allclose(free_cam.eye_m, follow_cam.eye_m)
    canvas = Canvas(ctx, *scene.window_size)
    scene.draw(canvas, painter, scene.worker.latest())
    assert not np.array_equal(_main(scene, canvas.read()), _main(scene, images[-1]))  # the view moved
    scene.handle("save")
    scene.worker.run_tasks()
    message = scene.worker.latest().payload["message"]
    mesh = scene.save_dir / "mesh.ply"
    assert (mesh.exists() and mesh.stat().st_size > 1000) or "no mesh" in message, message
    assert len((scene.save_dir / "trajectory.txt").read_text().splitlines()) == 1 + 6
    scene.handle("reset")
    scene.worker.run_tasks()
    assert scene.worker.fusion.trajectory == [] and len(scene.views.path) == 0


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "vkfusion", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=120)


def test_cli_view_headless_with_fusion_flags(tmp_path):
    out = _cli("view", "synthetic:frames=2,width=96,height=72", "--headless", "--save", str(tmp_path),
               "--map", "dense", "--resolution", "48", "--volume-size", "2.4", "--depth-max", "3.5", "--size", "96x72")
    assert out.returncode == 0, out.stderr
    out = _cli("view", "synthetic:frames=2,width=96,height=72", "--headless", "--save", str(tmp_path / "sparse"),
               "--voxel-size", "0.05", "--size", "96x72")
    assert out.returncode == 0, out.stderr
    for folder in (tmp_path, tmp_path / "sparse"):
        names = sorted(p.name for p in folder.iterdir() if p.name not in ("sparse", ".vkfusion-outputs"))
        assert names == ["frame_00000.png", "frame_00001.png", "mesh.ply", "trajectory.txt"]


def test_cli_view_without_display_fails_with_one_line():
    out = _cli("view", "synthetic:frames=2,width=96,height=72", "--voxel-size", "0.05",
               env={"DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and "glfw" in out.stderr


def test_offscreen_context_failure_is_one_clear_error():
    from vkfusion.viewer.gl import GLUnavailable, offscreen_context

    with pytest.raises(GLUnavailable, match="OpenGL 3.3 core") as info:
        offscreen_context(backend="no-such-backend")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("command", ["view", "ar"])
def test_ctrl_c_in_headless_view_and_ar_writes_the_mesh_and_trajectory(tmp_path, command):
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "vkfusion", command, "synthetic:frames=2000,width=96,height=72",
                             "--headless", "--save", str(tmp_path), "--voxel-size", "0.05"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(list(tmp_path.glob("frame_*.png"))) < 5 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr
    assert "(interrupted by SIGINT)" in stdout and "Traceback" not in stderr
    assert (tmp_path / "mesh.ply").stat().st_size > 1000 and (tmp_path / "trajectory.txt").is_file()
    assert 5 <= len(list(tmp_path.glob("frame_*.png"))) < 2000
