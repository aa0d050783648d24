"""tools/readme_pictures.py draws the README's viewer and AR pictures (the tests write none)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
from data_paths import REPO_ROOT
from PIL import Image


def test_tool_writes_every_picture(tmp_path):
    out = subprocess.run([sys.executable, str(REPO_ROOT / "tools" / "readme_pictures.py"), "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    names = ["ar.png", "viewer_color.png", "viewer_free.png", "viewer_normals.png", "viewer_shaded.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == names
    images = {n: np.asarray(Image.open(tmp_path / n)) for n in names}
    assert images["ar.png"].shape == (138, 160, 3)  # 160x120 colour + status line
    assert all(images[n].shape == (138, 240, 3) for n in names[1:])  # model panel + side panels
    assert len({images[n].tobytes() for n in names[1:]}) == 4  # four different views
    for name in names:
        assert (REPO_ROOT / "docs" / "images" / name).is_file()  # what README.md and docs/viewer.md show
