"""The TOML config reader (vkfusion.config_file.load_config) at the boundary: every value of the
wrong type or out of range is a DataError naming the file and the field, never a traceback later;
generated and mutated files (Hypothesis, derandomized, bounded examples) raise nothing else.

A longer fuzzing run before a release: VKFUSION_FUZZ_EXAMPLES=20000 pytest tests/unit/test_config_file.py
"""
from __future__ import annotations

import dataclasses
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vkfusion import FusionConfig
from vkfusion.config import MAX_ICP_ITERATIONS
from vkfusion.config_file import SECTIONS, defaults_toml, load_config
from vkfusion.errors import DataError

FUZZ = settings(max_examples=int(os.environ.get("VKFUSION_FUZZ_EXAMPLES", "150")), derandomize=True,
                database=None, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def read(tmp_path, text: str) -> FusionConfig:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return FusionConfig(**load_config(path))


@pytest.mark.parametrize("text, field", [
    ('voxel_size_m = "1cm"', "voxel_size_m must be a finite number"),
    ('color = "no"', "color must be true or false"),
    ("color = 1", "color must be true or false"),
    ('[health]\nmax_translation_step_m = "x"', "health.max_translation_step_m must be a finite number"),
    ('[relocalisation]\nenabled = "no"', "relocalisation.enabled must be true or false"),
    ("icp_iterations = 5", "icp_iterations must be a list of one or more integers"),
    ("icp_iterations = [0, 1.5, 4]", "icp_iterations must be a list of one or more integers"),
    ("pyramid_levels = 2.5", "pyramid_levels must be an integer"),
    ("pyramid_levels = true", "pyramid_levels must be an integer"),
    ("volume_resolution = [64, 64]", "volume_resolution must be a list of 3 integers"),
    ("depth_max_m = nan", "depth_max_m must be a finite number"),
    ("[features]\nmin_inliers = []", "features.min_inliers must be an integer"),
    ("health = 3", "health must be a table"),
    ("[health]\nnope = 1", "unknown field health.nope"),
])
def test_a_value_of_the_wrong_type_names_the_file_and_the_field(tmp_path, text, field):
    with pytest.raises(DataError, match=field) as info:
        read(tmp_path, text)
    assert str(tmp_path / "c.toml") in str(info.value)


@pytest.mark.parametrize("text, why", [
    (f"icp_iterations = [0, 0, {MAX_ICP_ITERATIONS + 1}]", "icp_iterations must be in 0"),
    ("[health]\nmin_inlier_ratio = 1.5", "HealthThresholds"),
    ("[health]\nmax_translation_step_m = -1.0", "HealthThresholds"),
    ("[relocalisation]\nferns = 100000000", "RelocalisationConfig"),
    ("[loop_closure]\nverify_candidates = 1000000", "LoopClosureConfig"),
])
def test_a_count_or_value_out_of_range_is_refused(tmp_path, text, why):
    with pytest.raises((DataError, ValueError), match=why):
        read(tmp_path, text)


def test_right_values_read_back(tmp_path):
    config = read(tmp_path, 'map = "dense"\nvolume_resolution = 64\ndepth_max_m = 3\n[health]\nmin_inliers = 100\n')
    assert config.volume_resolution == (64, 64, 64) and config.depth_max_m == 3.0
    assert config.health.min_inliers == 100
    assert read(tmp_path, defaults_toml()) == FusionConfig()


def _toml_values() -> st.SearchStrategy[str]:
    """TOML text of any value a field may be given: a bool, an integer, a float (nan, inf), a
    short string, or a list of them."""
    scalars = st.one_of(st.booleans().map(lambda b: "true" if b else "false"),
                        st.integers(-2**62, 2**62).map(str),
                        st.floats(allow_nan=True, allow_infinity=True).map(
                            lambda f: "nan" if f != f else ("inf" if f == float("inf") else
                                                            "-inf" if f == float("-inf") else repr(f))),
                        st.text(st.characters(min_codepoint=32, max_codepoint=126, exclude_characters='"\\'), max_size=6)
                        .map(lambda s: f'"{s}"'))
    return st.one_of(scalars, st.lists(scalars, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"))


def _table(cls) -> st.SearchStrategy[str]:
    """Up to five of cls's fields, each with any value (`_toml_values`), as TOML lines."""
    names = [f.name for f in dataclasses.fields(cls) if f.name not in SECTIONS]
    return st.lists(st.sampled_from(names), max_size=5, unique=True).flatmap(
        lambda keys: st.tuples(*[_toml_values().map(lambda v, k=k: f"{k} = {v}") for k in keys])
    ).map("\n".join)


FILES = st.tuples(_table(FusionConfig), *[_table(cls).map(lambda body, n=name: f"[{n}]\n{body}")
                                          for name, cls in SECTIONS.items()]).map("\n".join)


@FUZZ
@given(text=FILES)
def test_generated_files_raise_only_the_projects_errors(tmp_path_factory, text):
    try:
        read(tmp_path_factory.mktemp("fuzz"), text)
    except (DataError, ValueError):
        pass


@FUZZ
@given(data=st.data())
def test_mutated_default_files_raise_only_the_projects_errors(tmp_path_factory, data):
    text = bytearray(defaults_toml().encode())
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(text) - 1))
        text[i:i + 1] = data.draw(st.binary(max_size=3))
    path = tmp_path_factory.mktemp("fuzz") / "c.toml"
    path.write_bytes(bytes(text))
    try:
        FusionConfig(**load_config(path))
    except (DataError, ValueError):
        pass
