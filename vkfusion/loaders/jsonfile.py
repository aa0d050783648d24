"""Reading small JSON camera files with DataError on bad content."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

from ..errors import DataError


def read_json(path: Path) -> Any:
    """Parsed JSON of `path`; DataError naming the file and position on bad JSON."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except json.JSONDecodeError as e:
        raise DataError(path, f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DataError(path, f"cannot read ({e})") from None


def number(path: Path, obj: Mapping[str, Any], key: str) -> float:
    """obj[key] as a float; DataError when missing or not a number."""
    if not isinstance(obj, Mapping) or key not in obj:
        raise DataError(path, f"missing key {key!r}")
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DataError(path, f"key {key!r} must be a number, got {value!r}")
    return float(value)
