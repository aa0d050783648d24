"""What a test run changed in the checkout: tests must write only to temporary folders (tmp_path).

Two views, both taken at the start and the end of a run (tests/conftest.py): `checkout_state`,
git's view (tracked files changed or deleted, new files git does not ignore), and
`files_written_since`, every file under the checkout written during the run, ignored or not (a
folder in .gitignore hides nothing), apart from the caches and build folders that Python, pytest
and the build write themselves.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
from pathlib import Path

from data_paths import REPO_ROOT

SKIPPED_TOP = {".git", ".venv", "build"}  # the repository, the virtual environment, the native build
SKIPPED_ANYWHERE = {"__pycache__", ".pytest_cache"}


def checkout_state(root: Path = REPO_ROOT) -> dict[str, str]:
    """`git status --porcelain` entries of the checkout with a hash of each file's content
    (empty when git or the repository is not available)."""
    try:
        out = subprocess.run(["git", "status", "--porcelain", "-z"], cwd=root, capture_output=True,
                             check=True).stdout.decode()
    except (OSError, subprocess.CalledProcessError):
        return {}
    state = {}
    for entry in filter(None, out.split("\0")):
        path = root / entry[3:]
        state[entry] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""
    return state


def files_written_since(since_ns: int, root: Path = REPO_ROOT) -> list[str]:
    """Paths (relative to `root`) of the files under it modified at or after `since_ns`
    (time.time_ns()), skipping SKIPPED_TOP at the top and SKIPPED_ANYWHERE at any depth."""
    found = []
    for folder, dirs, files in os.walk(root):
        top = Path(folder) == root
        dirs[:] = [d for d in dirs if d not in SKIPPED_ANYWHERE and not d.endswith(".egg-info")
                   and not (top and d in SKIPPED_TOP)]
        for name in files:
            path = Path(folder) / name
            try:
                if path.lstat().st_mtime_ns >= since_ns:
                    found.append(path.relative_to(root).as_posix())
            except FileNotFoundError:  # removed while walking
                pass
    return sorted(found)
