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
import typing
from pathlib import Path
from typing import Any, Union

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


def _scalar(value: Any, kind: type) -> Any:
    """value as a TOML scalar of the field's kind (bool, int, float, str), or None when it is not
    one: true/false only for a bool, an integer for an int (not a bool), a finite integer or
    float for a float."""
    if kind is bool:
        return value if isinstance(value, bool) else None
    if isinstance(value, bool):
        return None
    if kind is int:
        return value if isinstance(value, int) else None
    if kind is float:
        return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None
    return value if isinstance(value, kind) else None


KIND_WORDS = {bool: "true or false", int: "an integer", float: "a finite number", str: "a string"}
PLURAL_WORDS = {bool: "booleans", int: "integers", float: "finite numbers", str: "strings"}


def typed_value(name: str, value: Any, hint: Any) -> Any:
    """A TOML value as the field's type hint asks (Optional[X]: X, as TOML has no null; a tuple:
    a list of its items' kind, of its length when fixed, or one such item); ValueError naming the
    field otherwise."""
    if typing.get_origin(hint) is Union:
        hint = next(h for h in typing.get_args(hint) if h is not type(None))
    if typing.get_origin(hint) is tuple:
        items = typing.get_args(hint)
        kind, length = (items[0], None) if len(items) == 2 and items[1] is Ellipsis else (items[0], len(items))
        if length is not None and not isinstance(value, list) and _scalar(value, kind) is not None:
            return _scalar(value, kind)  # one number for all three: FusionConfig says whether the field takes it
        what = f"a list of {length if length else 'one or more'} {PLURAL_WORDS[kind]}"
        if not isinstance(value, list) or (length is not None and len(value) != length) or not value:
            raise ValueError(f"{name} must be {what}, got {value!r}")
        out = [_scalar(v, kind) for v in value]
        if any(v is None for v in out):
            raise ValueError(f"{name} must be {what}, got {value!r}")
        return tuple(out)
    out = _scalar(value, hint)
    if out is None:
        raise ValueError(f"{name} must be {KIND_WORDS[hint]}, got {value!r}")
    return out


def _fields(path: Path, cls: type, values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """cls keyword arguments from a TOML table, each value checked against its field's type."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key not in known:
            what = f"{prefix}.{key}; [{prefix}] has" if prefix else f"{key!r}; FusionConfig has"
            raise DataError(path, f"unknown field {what} {', '.join(sorted(known))}")
        if key in SECTIONS and not prefix:
            if not isinstance(value, dict):
                raise DataError(path, f"{key} must be a table ([{key}])")
            section = _fields(path, SECTIONS[key], value, key)
            try:
                out[key] = SECTIONS[key](**section)
            except ValueError as exc:
                raise DataError(path, str(exc)) from None
            continue
        try:
            out[key] = typed_value(f"{prefix + '.' if prefix else ''}{key}", value, hints[key])
        except ValueError as exc:
            raise DataError(path, str(exc)) from None
    return out


def load_config(path: os.PathLike | str) -> dict[str, Any]:
    """FusionConfig keyword arguments from the TOML file at `path` (lists become tuples, the
    sections their dataclasses). DataError naming the file and the field for bad TOML, an
    unknown field, a value of the wrong type (`typed_value`) or out of its range."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise DataError(path, f"not a TOML file: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(path, f"cannot be read as a TOML file: {exc}") from None
    return _fields(path, FusionConfig, data)
