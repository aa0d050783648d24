"""The repository's own naming rule (native/stages/README.md) and references to its files hold, and
a test that writes into the checkout is caught."""
from __future__ import annotations

import os
import re
import subprocess
import time

from checkout import files_written_since
from data_paths import REPO_ROOT

PATH_REFERENCE = re.compile(r"(?<![\w./-])((?:tools|vkfusion|tests|docs|shaders|native)/[\w./-]+"
                            r"\.(?:py|md|comp|glsl|cpp|hpp|png|json|sh|txt|toml))\b")
TEXT_SUFFIXES = {".py", ".md", ".comp", ".glsl", ".cpp", ".hpp", ".toml", ".sh", ".txt"}
LOAD_KERNEL = re.compile(r'load_kernel\(\s*context_,\s*(?:[^"]*\?\s*)?"(\w+)"(?:\s*:\s*"(\w+)")?')
KERNEL_VARIANTS = re.compile(r'\b\w+_\(\s*context_,\s*"(\w+)",\s*sizeof\(')  # KernelVariants members


def tracked_text_files():
    names = subprocess.run(["git", "ls-files"], cwd=REPO_ROOT, capture_output=True, text=True, check=True).stdout
    return [REPO_ROOT / n for n in names.split() if (REPO_ROOT / n).suffix in TEXT_SUFFIXES or n == ".ci/run"]


def test_referenced_project_files_exist():
    missing = sorted({f"{path.relative_to(REPO_ROOT)}: {ref}" for path in tracked_text_files()
                      for ref in PATH_REFERENCE.findall(path.read_text(encoding="utf-8"))
                      if not (REPO_ROOT / ref).exists()})
    assert missing == []


def loaded_kernels(stage: str) -> list[str]:
    text = (REPO_ROOT / "native" / "stages" / f"{stage}.cpp").read_text()
    return [name for match in LOAD_KERNEL.findall(text) for name in match if name] + KERNEL_VARIANTS.findall(text)


def test_every_loaded_kernel_has_its_shader_and_the_shader_names_itself():
    stages = sorted(p.stem for p in (REPO_ROOT / "native" / "stages").glob("*.cpp"))
    kernels = [k for stage in stages for k in loaded_kernels(stage)]
    assert {"icp_reduce_shared", "tsdf_integrate", "sparse_raycast", "block_request"} <= set(kernels)  # found
    for kernel in kernels:
        shader = REPO_ROOT / "shaders" / f"{kernel}.comp"
        assert shader.is_file(), kernel
        assert shader.read_text().startswith(f"// {kernel}: "), shader


def test_icp_kernels_are_named_for_their_stage():
    assert sorted(loaded_kernels("icp")) == ["icp_downsample", "icp_intensity_band", "icp_intensity_convert",
                                             "icp_intensity_downsample", "icp_intensity_gradient", "icp_reduce",
                                             "icp_reduce_final",
                                             "icp_reduce_shared", "icp_transform"]


def test_a_file_written_anywhere_in_the_checkout_is_caught(tmp_path):
    """tests/conftest.py fails a run that wrote under the checkout, also into folders git ignores
    (the old output_dir wrote to an ignored test-output/ that git status never showed)."""
    for d in ("test-output", "pkg", ".venv", "build", "tests/__pycache__", "x.egg-info"):
        (tmp_path / d).mkdir(parents=True)
    (tmp_path / "pkg" / "old.py").write_text("")
    long_ago = time.time_ns() - 10**10
    os.utime(tmp_path / "pkg" / "old.py", ns=(long_ago, long_ago))  # written before the run
    since = time.time_ns() - 10**8  # file times come from a coarser clock, up to a tick behind time_ns
    for name in ("test-output/sphere.ply", "pkg/new.py", "top.txt", ".venv/lib.py", "build/x.o",
                 "tests/__pycache__/t.pyc", "x.egg-info/PKG-INFO"):
        (tmp_path / name).write_text("x")
    assert files_written_since(since, tmp_path) == ["pkg/new.py", "test-output/sphere.ply", "top.txt"]


def test_output_dir_is_outside_the_checkout(output_dir):
    assert output_dir.is_dir() and REPO_ROOT not in output_dir.resolve().parents
