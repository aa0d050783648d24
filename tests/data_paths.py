"""Where the shared real RGB-D data lives, and a skip when it is absent."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    """$VKFUSION_DATA_DIR, else <repo root>/../shared/data."""
    return Path(os.environ.get("VKFUSION_DATA_DIR") or REPO_ROOT.parent / "shared" / "data")


def dataset(name: str) -> Path:
    """Path of shared data set `name`, or pytest.skip naming what is missing."""
    path = data_dir() / name
    if not path.is_dir():
        pytest.skip(f"real data {name!r} not found at {path} (set VKFUSION_DATA_DIR to the shared data folder)")
    return path
