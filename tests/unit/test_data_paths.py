"""Missing real data skips a test, or fails it under VKFUSION_REQUIRE_DATA=1 (as .ci/run sets)."""
from __future__ import annotations

import data_paths
import pytest
from data_paths import REPO_ROOT, dataset, locate


@pytest.fixture(autouse=True)
def _own_missing_list(monkeypatch):
    """These tests look for absent data on purpose; keep it out of the run's missing-data line."""
    monkeypatch.setattr(data_paths, "missing", set())


def test_missing_data_skips_naming_it(tmp_path, monkeypatch):
    monkeypatch.setenv("VKFUSION_DATA_DIR", str(tmp_path / "absent"))
    monkeypatch.delenv("VKFUSION_REQUIRE_DATA", raising=False)
    with pytest.raises(pytest.skip.Exception, match="'7scenes-redkitchen' not found"):
        locate("7scenes-redkitchen")
    assert data_paths.missing == {"7scenes-redkitchen"}


def test_missing_data_fails_when_required(tmp_path, monkeypatch):
    monkeypatch.setenv("VKFUSION_DATA_DIR", str(tmp_path / "absent"))
    monkeypatch.setenv("VKFUSION_REQUIRE_DATA", "1")
    expected = r"'7scenes-redkitchen' not found at .*absent.*VKFUSION_REQUIRE_DATA=1 makes missing real data a failure"
    with pytest.raises(pytest.fail.Exception, match=expected):
        locate("7scenes-redkitchen")


def test_present_data_is_found(tmp_path, monkeypatch):
    (tmp_path / "set").mkdir()
    monkeypatch.setenv("VKFUSION_DATA_DIR", str(tmp_path))
    monkeypatch.setenv("VKFUSION_REQUIRE_DATA", "1")
    assert locate("set") == tmp_path / "set"


def test_ci_requires_the_data_and_runs_the_readme_test_command():
    ci = (REPO_ROOT / ".ci" / "run").read_text()
    readme = (REPO_ROOT / "README.md").read_text()
    command = "./tools/setup.sh && VKFUSION_VALIDATION=1 .venv/bin/python -m pytest -q -n 2 --dist loadfile"
    assert f"```sh\n{command}\n```" in readme
    assert ci.rstrip().endswith(command)
    assert "export VKFUSION_REQUIRE_DATA=1\n" in ci


def test_real_data_test_without_marker_fails():
    """dataset() refuses a test not marked realdata (so `-m "not realdata"` deselects every user)."""
    with pytest.raises(pytest.fail.Exception, match="test_real_data_test_without_marker_fails uses real data "
                                                    "'7scenes-redkitchen' but is not marked realdata"):
        dataset("7scenes-redkitchen")
