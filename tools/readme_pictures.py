"""Regenerate the viewer and AR pictures of README.md and docs/viewer.md (headless, EGL).

    python tools/readme_pictures.py [--out docs/images]

Fuses the synthetic room at 160x120 into a 128^3 volume and draws, as `vkfusion view --headless`
and `vkfusion ar --headless` do: viewer_shaded.png (the last of 6 frames, follow camera),
viewer_normals.png and viewer_color.png (the other render modes), viewer_free.png (the free
orbit camera dragged by (40, 10) px) and ar.png (the last of 8 frames, anchor after 3, 150
balls). The tests check the same views but write nothing into the repository.
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

import numpy as np

SIZE = (160, 120)
NAMES = ("viewer_shaded.png", "viewer_normals.png", "viewer_color.png", "viewer_free.png", "ar.png")


def _loader(n_frames: int):
    from vkfusion.loaders import SyntheticLoader

    return SyntheticLoader(n_frames=n_frames, width=SIZE[0], height=SIZE[1])


def _config():
    from vkfusion.config import FusionConfig

    return FusionConfig(map="dense", volume_resolution=(128, 128, 128))


def _last_image(scene) -> np.ndarray:
    from vkfusion.viewer.headless import run_headless

    images: list[np.ndarray] = []
    run_headless(scene, None, on_image=lambda i, rgb: images.append(rgb))
    return images[-1]


def viewer_pictures() -> dict[str, np.ndarray]:
    """The four viewer pictures, (H, W, 3) uint8 RGB by file name."""
    from vkfusion.viewer import build_viewer
    from vkfusion.viewer.gl import offscreen_context
    from vkfusion.viewer.renderer import Canvas, Painter

    scene = build_viewer(_loader(6), _config(), size=SIZE)
    pictures = {"viewer_shaded.png": _last_image(scene)}
    ctx = offscreen_context()
    try:
        painter = Painter(ctx)

        def draw() -> np.ndarray:
            scene.worker.run_tasks()
            canvas = Canvas(ctx, *scene.window_size)
            scene.draw(canvas, painter, scene.worker.latest())
            return canvas.read()

        for mode in ("normals", "color"):
            while scene.state.mode != mode:
                scene.handle("mode")
            pictures[f"viewer_{mode}.png"] = draw()
        scene.handle("camera")
        scene.on_drag(40, 10)
        pictures["viewer_free.png"] = draw()
    finally:
        ctx.release()
    return pictures


def ar_picture() -> np.ndarray:
    """The AR picture, (H, W, 3) uint8 RGB."""
    from vkfusion.ar import build_ar

    return _last_image(build_ar(_loader(8), _config(), place_after=3, n_balls=150))


def write_pictures(out: Path) -> list[Path]:
    """Draw every picture and write it to `out` (created); returns the paths in NAMES order."""
    from PIL import Image

    from vkfusion.io.files import atomic_output, output_folder

    out = output_folder(out)
    pictures = {**viewer_pictures(), "ar.png": ar_picture()}
    paths = []
    for name in NAMES:
        with atomic_output(out / name) as tmp:
            Image.fromarray(pictures[name]).save(tmp, format="png")
        paths.append(out / name)
    return paths


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "images",
                        help="folder for the PNGs (default: docs/images of this checkout)")
    for path in write_pictures(parser.parse_args(argv).out):
        print(path)


if __name__ == "__main__":
    main()
