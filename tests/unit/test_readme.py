"""README.md's Python example runs as written and names only what exists."""
from __future__ import annotations

import dataclasses
import re

import pytest
import trimesh
from data_paths import REPO_ROOT, data_dir, dataset

from vkfusion.fusion import TrackingResult

README = (REPO_ROOT / "README.md").read_text()
SNIPPETS = re.findall(r"```python\n(.*?)```", README, re.DOTALL)
FIELDS = {f.name for f in dataclasses.fields(TrackingResult)}


def test_readme_has_a_python_example():
    assert len(SNIPPETS) == 1 and "fusion.process(frame)" in SNIPPETS[0]


def test_readme_names_only_tracking_result_fields_that_exist():
    listed = [name for line in SNIPPETS[0].splitlines() if "fusion.process(" in line and "#" in line
              for name in re.findall(r"\w+", line.split("#", 1)[1])]
    used = re.findall(r"\bresult\.(\w+)", SNIPPETS[0])
    assert listed and set(listed) - FIELDS == set()
    assert used and set(used) - FIELDS == set()
    paragraph = README[README.index("`process` returns a `TrackingResult`"):].split("\n\n")[0]
    described = re.findall(r"`(\w+)`", paragraph)
    assert described and set(described) - FIELDS - {"process", "TrackingResult"} == set()


@pytest.mark.realdata
@pytest.mark.slow
def test_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    dataset("7scenes-redkitchen")
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "data").symlink_to(data_dir().resolve())  # the example's ../shared/data
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    exec(compile(SNIPPETS[0], "README.md", "exec"), {"__name__": "readme"})
    mesh = trimesh.load(tmp_path / "work" / "kitchen.ply")
    assert len(mesh.vertices) > 10000
    assert "lost" not in capsys.readouterr().out  # the kitchen tracks
