"""FusionConfig as a TOML file: `vkfusion config` writes the defaults, `--config FILE` reads one.

The file holds FusionConfig's fields under the same names and units (metres, degrees, MiB), the
`health`, `features`, `relocalisation` and `loop_closure` sections as tables. A field left out takes its default; one whose
default is automatic (None: the truncation, the map budget, the dense box) is written as a comment
saying so, since TOML has no null. Flags on the command line override the file.
"""
from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from pathlib import Path
from typing import Any

from .config import (DEFAULT_MAP_BUDGET_CAP_MB, DEFAULT_MAP_BUDGET_SHARE, DEFAULT_VOXEL_SIZE_M,
                     DENSE_DEFAULT_RESOLUTION, DENSE_DEFAULT_SIZE_M, MIN_TRUNCATION_M, PREDICTION_MIN_WIDTH_PX,
                     TRUNCATION_VOXELS, FeatureConfig, FusionConfig, HealthThresholds, LoopClosureConfig,
                     RelocalisationConfig)
from .errors import DataError

SECTIONS = {"health": HealthThresholds, "features": FeatureConfig, "relocalisation": RelocalisationConfig,
            "loop_closure": LoopClosureConfig}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)) and math.isfinite(v):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r}")


AUTOMATIC = {  # what an automatic (None) field becomes, from the defaults in vkfusion.config
    "voxel_size_m": f"{DEFAULT_VOXEL_SIZE_M:g} m for the sparse map; dense: from the box",
    "volume_resolution": f"dense: {DENSE_DEFAULT_RESOLUTION} per axis unless the size and voxel size say otherwise",
    "volume_size_m": f"dense: {DENSE_DEFAULT_SIZE_M:g} m per axis unless the resolution and voxel size say otherwise",
    "volume_origin_m": "dense: the box centred on the first camera's optical axis",
    "truncation_m": f"{TRUNCATION_VOXELS:g} voxels, at least {MIN_TRUNCATION_M * 100:g} cm",
    "map_budget_mb": f"{DEFAULT_MAP_BUDGET_SHARE:g} of the device-local memory, at most {DEFAULT_MAP_BUDGET_CAP_MB} MiB",
    "prediction_level": f"the coarsest pyramid level at least {PREDICTION_MIN_WIDTH_PX} pixels wide, at most 2",
}


def defaults_toml() -> str:
    """FusionConfig's defaults as a TOML file that `load_config` reads back to FusionConfig()."""
    given = FusionConfig()._given  # the values as given, before the automatic ones are resolved
    text = ["# vkfusion FusionConfig (vkfusion run --config FILE); units as the names say"]
    for f in dataclasses.fields(FusionConfig):
        if f.name not in SECTIONS:
            v = given[f.name]
            text.append(f"# {f.name}: automatic ({AUTOMATIC[f.name]})" if v is None else f"{f.name} = {_value(v)}")
    for name, cls in SECTIONS.items():
        text += ["", f"[{name}]", *(f"{f.name} = {_value(getattr(cls(), f.name))}" for f in dataclasses.fields(cls))]
    return "\n".join(text) + "\n"


def load_config(path: os.PathLike | str) -> dict[str, Any]:
    """FusionConfig keyword arguments from the TOML file at `path` (lists become tuples, the
    sections their dataclasses). DataError naming the file for bad TOML or an unknown field."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise DataError(path, f"not a TOML file: {exc}") from None
    known = {f.name for f in dataclasses.fields(FusionConfig)}
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise DataError(path, f"unknown field {key!r}; FusionConfig has {', '.join(sorted(known))}")
        if key in SECTIONS:
            if not isinstance(value, dict):
                raise DataError(path, f"{key} must be a table ([{key}])")
            section = {f.name for f in dataclasses.fields(SECTIONS[key])}
            unknown = sorted(set(value) - section)
            if unknown:
                raise DataError(path, f"unknown field {key}.{unknown[0]}; [{key}] has {', '.join(sorted(section))}")
            try:
                out[key] = SECTIONS[key](**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
            except (TypeError, ValueError) as exc:
                raise DataError(path, str(exc)) from None
        else:
            out[key] = tuple(value) if isinstance(value, list) else value
    return out
