"""`vkfusion demo`: fuse the built-in synthetic room and render a picture of the result."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from .config import FusionConfig
from .se3 import inverse


def render_overview(fusion, sequence, path: Path, width: int = 800, height: int = 600) -> Path:
    """A shaded picture of the fused model seen from above and behind the first camera."""
    from PIL import Image

    from .io.files import atomic_output

    up = inverse(sequence.T_scene_cam0)[:3, :3] @ np.array([0.0, 0.0, 1.0])
    target = np.array([0.0, 0.0, 2.0])
    eye = -0.2 * np.array([0.0, 0.0, 1.0]) + 1.0 * up
    image, _ = fusion.volume.render(eye, target, up=up, fov_y_deg=60.0, width=width, height=height,
                                    near_m=0.05, far_m=15.0, mode="color" if fusion.config.color else "shaded")
    with atomic_output(path) as tmp:
        Image.fromarray(image).save(tmp)
    return path


def demo_loader(frames: int = 60, width: int = 640, height: int = 480):
    """The built-in synthetic room's loader: `frames` frames, seed 0."""
    from .loaders import SyntheticLoader

    if int(frames) != frames or frames < 2:
        raise ValueError(f"--frames must be an integer >= 2, got {frames!r}")
    return SyntheticLoader(n_frames=int(frames), width=width, height=height, seed=0)


def run_demo(out_dir, frames: int = 60, device: Optional[str] = None, width: int = 640,
             height: int = 480, loader=None) -> dict[str, Path]:
    """Fuse `frames` synthetic frames (tracking on, ground truth only for evaluation) into `out_dir`
    (loader: `demo_loader`'s, None = a new one).

    Returns the paths of the mesh, trajectory, summary and rendered picture; summary.json's
    outputs name the picture too.
    """
    import json

    from .io.files import record_output
    from .run import OutputChoices, run_sequence, write_json

    loader = demo_loader(frames, width, height) if loader is None else loader
    out = Path(out_dir)
    config = FusionConfig()
    result = run_sequence(loader, config, out, device=device, keep_fusion=True,
                          choices=OutputChoices(picture=False))  # the demo renders its own view of the room
    picture = render_overview(result.fusion, loader.sequence, out / "render.png")
    record_output(picture)
    summary = json.loads(result.summary_path.read_text())
    summary["outputs"][picture.name] = "written"
    write_json(result.summary_path, summary)
    return {"mesh": result.mesh_path, "trajectory": result.trajectory_path, "summary": result.summary_path,
            "picture": picture}
