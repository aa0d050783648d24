"""Where the shared real RGB-D data lives, and what a test does when it is absent.

Absent data skips the test with the reason, unless VKFUSION_REQUIRE_DATA=1 (set by .ci/run):
then the test fails naming the missing data set, so CI cannot go green without its real-data
checks. A test that uses real data must be marked `realdata` (checked when it asks for it).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
REQUIRE_DATA = "VKFUSION_REQUIRE_DATA"
_current_item: Optional[pytest.Item] = None
missing: set[str] = set()  # data sets asked for but absent, listed at the end of the run


def data_dir() -> Path:
    """$VKFUSION_DATA_DIR, else <repo root>/../shared/data."""
    return Path(os.environ.get("VKFUSION_DATA_DIR") or REPO_ROOT.parent / "shared" / "data")


def data_required() -> bool:
    """True when VKFUSION_REQUIRE_DATA is set to anything but '' or '0'."""
    return os.environ.get(REQUIRE_DATA, "0") not in ("", "0")


def locate(name: str) -> Path:
    """Path of shared data set `name`; when it is absent, pytest.fail (data required) or
    pytest.skip, either naming the data set and where it was looked for."""
    path = data_dir() / name
    if not path.is_dir():
        missing.add(name)
        where = f"real data {name!r} not found at {path} (set VKFUSION_DATA_DIR to the shared data folder)"
        if data_required():
            pytest.fail(f"{where}; {REQUIRE_DATA}=1 makes missing real data a failure", pytrace=False)
        pytest.skip(where)
    return path


def set_current_item(item: Optional[pytest.Item]) -> None:
    """The running test (tests/conftest.py sets it), for the marker check in `dataset`."""
    global _current_item
    _current_item = item


def dataset(name: str) -> Path:
    """`locate(name)` for the running test, which must carry the `realdata` marker."""
    if _current_item is not None and _current_item.get_closest_marker("realdata") is None:
        pytest.fail(f"{_current_item.nodeid} uses real data {name!r} but is not marked realdata", pytrace=False)
    return locate(name)
