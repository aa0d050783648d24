"""Shared fixtures: one Vulkan context for the session, validation asserted clean after each test.

Validation is on unless VKFUSION_VALIDATION=0 is set explicitly; every test that touched Vulkan
fails if the Khronos validation layer reported anything during it. A run that changed the
checkout (a tracked file, a new file, or any file written under it, ignored or not: see
tests/checkout.py) fails at the end, naming the files; tests write to tmp_path, Hypothesis to a
temporary folder.
"""
from __future__ import annotations

import atexit
import os
import pathlib
import shutil
import tempfile
import time

import pytest
from hypothesis import configuration as hypothesis_configuration

os.environ.setdefault("VKFUSION_VALIDATION", "1")
_HYPOTHESIS_HOME = tempfile.mkdtemp(prefix="vkfusion-hypothesis-")  # its caches, outside the checkout
hypothesis_configuration.set_hypothesis_home_dir(_HYPOTHESIS_HOME)
atexit.register(shutil.rmtree, _HYPOTHESIS_HOME, True)

import data_paths
from checkout import checkout_state, files_written_since
from data_paths import set_current_item

_CHECKOUT = pytest.StashKey[dict]()  # checkout_state() when the run started
_STARTED_NS = pytest.StashKey[int]()  # time.time_ns() when the run started
_CHANGED = pytest.StashKey[list]()  # files the run changed


def pytest_sessionstart(session):
    session.config.stash[_STARTED_NS] = time.time_ns()
    session.config.stash[_CHECKOUT] = checkout_state()


def pytest_sessionfinish(session, exitstatus):
    """Fail the run when the tests changed the checkout."""
    before, after = session.config.stash.get(_CHECKOUT, {}), checkout_state()
    changed = {k[3:] for k in set(before) | set(after) if before.get(k) != after.get(k)}
    changed = sorted(changed | set(files_written_since(session.config.stash[_STARTED_NS])))
    if changed:
        session.config.stash[_CHANGED] = changed
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_runtest_setup(item):
    """Tell data_paths which test runs (before its fixtures), so `dataset()` can check its marker."""
    set_current_item(item)


def pytest_runtest_teardown(item, nextitem):
    set_current_item(None)


def pytest_terminal_summary(terminalreporter):
    """Name the files the run changed, and the real data sets that tests asked for and did not find."""
    changed = terminalreporter.config.stash.get(_CHANGED, [])
    if changed:
        terminalreporter.write_line(f"FAILED: the tests changed the checkout (tests must write to tmp_path): "
                                    f"{', '.join(changed)}", red=True)
    if data_paths.missing:
        verdict = "failed" if data_paths.data_required() else "skipped"
        terminalreporter.write_line(f"real data missing under {data_paths.data_dir()} ({verdict} the tests that need "
                                    f"it): {', '.join(sorted(data_paths.missing))}")


@pytest.fixture(scope="session")
def ctx():
    """The session's shared Vulkan context (validation on unless disabled)."""
    from vkfusion.engine import default_context

    context = default_context()
    if os.environ.get("VKFUSION_VALIDATION", "0") not in ("", "0"):
        assert context.validation, "VKFUSION_VALIDATION is set but the validation layer is not active"
    return context


@pytest.fixture(autouse=True)
def _validation_clean(request):
    """Fail any test during which the validation layer reported a message."""
    native = _native_if_loaded()
    if native is not None:
        native.clear_validation_messages()
    yield
    native = _native_if_loaded()
    if native is not None:
        messages = list(native.validation_messages())
        native.clear_validation_messages()
        assert not messages, "validation messages:\n" + "\n".join(messages)


def _native_if_loaded():
    import sys

    return sys.modules.get("vkfusion._native")


@pytest.fixture
def output_dir(tmp_path) -> pathlib.Path:
    """A per-test folder for artefacts (images, meshes) to look at after the run: under pytest's
    temporary folder (it keeps the last 3 runs' folders, /tmp/pytest-of-$USER/pytest-N/<test>/),
    never in the checkout."""
    path = tmp_path / "output"
    path.mkdir()
    return path
