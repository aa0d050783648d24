"""The header comment of every shader says what the kernel is, and its references resolve.

Every shaders/*.comp starts with a comment block: `// <name>: <purpose>`, then (each starting a
line) `Bindings:`, `Push constants:`, `Local size:` and `Reference:` fields; a field goes on over
the following lines indented past `// `. A shaders/include/*.glsl may have a `Reference:` too.

A Reference names the numpy reference the kernel is tested against by its full dotted path
(`vkfusion.reference.tsdf.integrate`, `numpy.cumsum`): each such name must import, and the field
must hold at least one. There are no short forms: a code name (a snake_case word) outside a dotted
path or a file path fails, so that a renamed reference cannot hide behind a bare name.
"""
from __future__ import annotations

import importlib
import re

import pytest
from data_paths import REPO_ROOT

SHADERS = REPO_ROOT / "shaders"
KERNELS = sorted(SHADERS.glob("*.comp"))
INCLUDES = sorted((SHADERS / "include").glob("*.glsl"))
REQUIRED = ("Bindings", "Push constants", "Local size", "Reference")
FIELD = re.compile(r"^// ([A-Z][A-Za-z ]*?): ?(.*)$")
DOTTED = re.compile(r"\b(?:vkfusion|numpy)(?:\.\w+)+")
FILE_PATH = re.compile(r"\b(?:tests|shaders|vkfusion|native|tools)/[\w./-]+")
CODE_NAME = re.compile(r"\b\w*_\w*\b")
LOCAL_SIZE_LAYOUT = re.compile(r"layout\s*\(([^)]*local_size_[xyz][^)]*)\)\s*in\s*;")
INCLUDE = re.compile(r'^#include\s+"([\w.]+)"', re.M)
DEFINE = re.compile(r"^#define\s+(\w+)\s+(\d+)\s*$", re.M)


def header(path) -> list[str]:
    """The leading `//` comment lines of a shader source."""
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("//"):
            break
        lines.append(line)
    return lines


def fields(lines: list[str]) -> dict[str, str]:
    """Header fields by name: `// Name: text` plus the lines indented past `// ` that follow it."""
    out: dict[str, str] = {}
    name = None
    for line in lines:
        m = FIELD.match(line)
        if m and m.group(1) in out:
            raise AssertionError(f"field {m.group(1)!r} given twice")
        if m:
            name = m.group(1)
            out[name] = m.group(2).strip()
        elif name is not None and line.startswith("//  "):
            out[name] += " " + line[2:].strip()
        else:
            name = None
    return out


def resolve(dotted: str):
    """The object a dotted path names: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:n]))
        except ImportError:
            continue
        for attr in parts[n:]:
            obj = getattr(obj, attr)  # AttributeError: no such reference
        return obj
    raise ImportError(dotted)


def reference_problems(text: str) -> list[str]:
    """What is wrong with a Reference field's text (empty when every name resolves)."""
    names = DOTTED.findall(text)
    problems = [] if names else ["names no reference by its dotted path (vkfusion.reference.<module>.<name>)"]
    for name in names:
        try:
            resolve(name)
        except (ImportError, AttributeError):
            problems.append(f"{name} does not exist")
    rest = FILE_PATH.sub(" ", DOTTED.sub(" ", text))
    problems += [f"{word!r} is not a full dotted path" for word in CODE_NAME.findall(rest)]
    return problems


def source_with_includes(path, seen=None) -> str:
    """The shader's text followed by that of the project includes it pulls in (recursively)."""
    seen = set() if seen is None else seen
    text = path.read_text(encoding="utf-8")
    for name in INCLUDE.findall(text):
        inc = SHADERS / "include" / name
        if inc not in seen and inc.is_file():
            seen.add(inc)
            text += "\n" + source_with_includes(inc, seen)
    return text


def declared_local_size(path) -> tuple[int, int, int]:
    source = source_with_includes(path)
    macros = dict(DEFINE.findall(source))
    (decl,) = LOCAL_SIZE_LAYOUT.findall(source)
    size = {"x": 1, "y": 1, "z": 1}
    for axis, value in re.findall(r"local_size_([xyz])\s*=\s*(\w+)", decl):
        size[axis] = int(macros.get(value, value))
    return size["x"], size["y"], size["z"]


@pytest.mark.parametrize("path", KERNELS, ids=lambda p: p.name)
def test_every_kernel_has_a_full_header(path):
    lines = header(path)
    assert lines and lines[0].startswith(f"// {path.stem}: ") and len(lines[0]) > len(path.stem) + 12, \
        f"{path.name} must start with '// {path.stem}: <what it does>'"
    found = fields(lines)
    missing = [f for f in REQUIRED if not found.get(f)]
    assert missing == [], f"{path.name}: header lacks {missing} (each field starts a line: '// Name: ...')"


@pytest.mark.parametrize("path", KERNELS, ids=lambda p: p.name)
def test_header_local_size_is_the_declared_one(path):
    m = re.match(r"(\d+)(?: x (\d+))?(?: x (\d+))?\b", fields(header(path))["Local size"])
    assert m, f"{path.name}: Local size must start with 'X', 'X x Y' or 'X x Y x Z'"
    said = tuple(int(v) if v else 1 for v in m.groups())
    assert said == declared_local_size(path), path.name


@pytest.mark.parametrize("path", KERNELS + INCLUDES, ids=lambda p: p.name)
def test_references_resolve(path):
    text = fields(header(path)).get("Reference")
    if text is None:
        assert path.suffix == ".glsl", path.name  # kernels must have one (test above); includes may
        assert not any("Reference" in line for line in header(path)), f"{path.name}: 'Reference:' must start a line"
        return
    assert reference_problems(text) == [], f"{path.name}: Reference: {text}"


def test_the_checks_catch_what_they_are_for():
    assert reference_problems("vkfusion.reference.tsdf.integrate") == []
    assert reference_problems("numpy.cumsum (see marching_cubes_scan.comp)") != []  # a bare code name
    assert reference_problems("vkfusion.reference.raycast.render") == ["vkfusion.reference.raycast.render does not exist"]
    assert reference_problems("vkfusion.reference.nowhere.f") == ["vkfusion.reference.nowhere.f does not exist"]
    assert reference_problems("vkfusion.reference.surface_measurement.vertex_map / normal_map") == \
        ["'normal_map' is not a full dotted path"]
    assert reference_problems("the allocated set") != []
    assert reference_problems("vkfusion.reference.icp.icp_reduce (tests/shaders/test_icp_reduce.py)") == []
    assert fields(["// k: x", "// Bindings: 0 a,", "//   1 b", "// Reference: vkfusion.x,", "//   numpy.y"]) == \
        {"Bindings": "0 a, 1 b", "Reference": "vkfusion.x, numpy.y"}
