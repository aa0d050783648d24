"""The saved-map file (`--save-map`, SparseTSDFVolume.save, TSDFVolume.save) read at the boundary.

A map file is an .npz (a zip of .npy arrays, no pickled objects). `read_map_file` checks every
array's header (dtype, shape, the size it claims against the zip entry's and the machine's
memory) before anything is allocated, then the values: the format version, the map kind, a
positive voxel size, truncation and weight cap, block keys of an integer type within the map's
key range and none twice, voxels of one block each, rigid 4x4 poses. Anything else is a
DataError naming the file and the field.
"""
from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ..errors import DataError, PathLike

MAP_FORMAT_VERSION = 1  # written as format_version; files without one are of version 1
BLOCK_VOXELS = 512  # 8^3 voxels per sparse block (vkfusion.maps.sparse_tsdf_volume.BLOCK_VOXELS)
KEY_RANGE = 1 << 20  # |block coordinate| < KEY_RANGE: the host store packs 21 bits per axis
MAX_DENSE_VOXELS = 512 ** 3
SMALL_BYTES = 1 << 12  # arrays up to this size are read with the header (metadata, poses)


@dataclass(frozen=True)
class Field:
    """What one array of a map file must be: dtype kinds ('f' float, 'i' signed, 'u' unsigned,
    'b' bool, 'U' string), shape with None for the block count, and whether it must be there."""

    kinds: str
    shape: tuple
    required: bool = True


SCALAR_FIELDS = {"map": Field("U", ()), "voxel_size_m": Field("fiu", ()), "truncation_m": Field("fiu", ()),
                 "max_weight": Field("fiu", ()), "color": Field("b", ()),
                 "format_version": Field("iu", (), required=False)}
SPARSE_FIELDS = {**SCALAR_FIELDS, "device_budget_bytes": Field("iu", (), required=False),
                 "block_keys": Field("iu", (None, 3)), "tsdf_packed": Field("u", (None, BLOCK_VOXELS)),
                 "color_packed": Field("u", (None, BLOCK_VOXELS), required=False),
                 "fusion_T_world_cam": Field("f", (4, 4), required=False),
                 "fusion_velocity": Field("f", (4, 4), required=False),
                 "fusion_has_pose": Field("b", (), required=False),
                 "fusion_color_frames": Field("iu", (), required=False)}
DENSE_FIELDS = {**SCALAR_FIELDS, "map": Field("U", (), required=False), "resolution": Field("iu", (3,)),
                "origin_m": Field("fiu", (3,)), "tsdf_packed": Field("u", (None,)),
                "color_packed": Field("u", (None,), required=False)}


def _memory_bytes() -> int:
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 1 << 40


def _header(path: PathLike, archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> tuple[tuple, np.dtype]:
    """(shape, dtype) from an entry's .npy header, read without its data."""
    name = info.filename[:-4]
    try:
        with archive.open(info) as f:
            version = np.lib.format.read_magic(f)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _, dtype = read(f, max_header_size=10_000)
            header_bytes = f.tell()
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, SyntaxError) as exc:
        raise DataError(path, f"{name}: not an .npy array ({' '.join(str(exc).split())})") from None
    if dtype.hasobject or dtype.kind == "V":
        raise DataError(path, f"{name}: holds {dtype} data; a map file holds plain numbers and strings only")
    size = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if size != info.file_size - header_bytes:
        raise DataError(path, f"{name}: its header says {shape} {dtype} ({size} bytes), the file holds "
                              f"{info.file_size - header_bytes}")
    if size > _memory_bytes():
        raise DataError(path, f"{name}: {shape} {dtype} ({size / 2**30:.1f} GiB) is more than this machine's memory")
    return tuple(shape), dtype


def _check_field(path: PathLike, name: str, shape: tuple, dtype: np.dtype, field: Field) -> None:
    if dtype.kind not in field.kinds:
        raise DataError(path, f"{name}: {dtype} data where a map file has {_kinds(field.kinds)}")
    if len(shape) != len(field.shape) or any(w is not None and s != w for s, w in zip(shape, field.shape)):
        want = "(" + ", ".join("N" if w is None else str(w) for w in field.shape) + ("," if len(field.shape) == 1 else "") + ")"
        raise DataError(path, f"{name}: shape {shape} where a map file has {want}")


def _kinds(kinds: str) -> str:
    words = {"f": "floats", "i": "integers", "u": "unsigned integers", "b": "a bool", "U": "a string"}
    return " or ".join(words[k] for k in kinds)


def read_map_file(path: PathLike, arrays: bool = True) -> dict[str, Any]:
    """The checked contents of a map file: {name: numpy array} (0-d arrays for the scalars), the
    block arrays left out when arrays is False (the metadata alone). DataError naming the file
    and the field for anything a map file cannot hold (module docstring)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise DataError(path, "no such map file" if not os.path.exists(path) else "not a file")
    if not zipfile.is_zipfile(path):
        raise DataError(path, "not a saved vkfusion map (an .npz written by --save-map)")
    try:
        with zipfile.ZipFile(path) as archive:
            infos = [i for i in archive.infolist() if not i.is_dir()]
            names = [i.filename[:-4] for i in infos]
            if any(not i.filename.endswith(".npy") for i in infos) or len(set(names)) != len(names):
                raise DataError(path, "not a saved vkfusion map: its entries are not one .npy array each")
            headers = {n: _header(path, archive, i) for n, i in zip(names, infos)}
            fields = _fields_of(path, headers)
            out = {}
            for name, info in zip(names, infos):
                if name not in fields:
                    continue
                shape, dtype = headers[name]
                if arrays or np.prod(shape, dtype=object) * dtype.itemsize <= SMALL_BYTES:
                    with archive.open(info) as f:
                        out[name] = np.lib.format.read_array(f, allow_pickle=False)
    except DataError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError) as exc:
        raise DataError(path, f"not a readable map file ({' '.join(str(exc).split())})") from None
    _check_values(path, out, headers)
    return out


def _fields_of(path: str, headers: dict[str, tuple]) -> dict[str, Field]:
    """The schema of the file's kind, every array checked against it."""
    if "map" in headers:
        shape, dtype = headers["map"]
        _check_field(path, "map", shape, dtype, SCALAR_FIELDS["map"])
    sparse = "block_keys" in headers or "map" in headers and "resolution" not in headers
    fields = SPARSE_FIELDS if sparse else DENSE_FIELDS
    missing = sorted(n for n, f in fields.items() if f.required and n not in headers)
    if missing:
        raise DataError(path, f"not a saved vkfusion map: no {', '.join(missing)}")
    for name, (shape, dtype) in headers.items():
        if name in fields:
            _check_field(path, name, shape, dtype, fields[name])
    if sparse:
        n = headers["block_keys"][0][0]
        for name in ("tsdf_packed", "color_packed"):
            if name in headers and headers[name][0][0] != n:
                raise DataError(path, f"{name}: {headers[name][0][0]} blocks where block_keys has {n}")
    return fields


def _check_values(path: str, out: dict[str, Any], headers: dict[str, tuple]) -> None:
    version = int(out.get("format_version", MAP_FORMAT_VERSION))
    if version != MAP_FORMAT_VERSION:
        raise DataError(path, f"format_version {version}: this vkfusion reads map files of version {MAP_FORMAT_VERSION}")
    kind = str(out["map"]) if "map" in out else "dense"
    if kind not in ("sparse", "dense"):
        raise DataError(path, f"map: {kind!r}, neither 'sparse' nor 'dense'")
    for name in ("voxel_size_m", "truncation_m", "max_weight"):
        value = float(out[name])
        if not (np.isfinite(value) and value > 0):
            raise DataError(path, f"{name}: {value}, not a positive number")
    if bool(out["color"]) and "color_packed" not in headers:
        raise DataError(path, "color: true, but there is no color_packed")
    for name in ("fusion_T_world_cam", "fusion_velocity"):
        if name in out:
            _check_pose(path, name, out[name])
    if "block_keys" in out:
        _check_keys(path, out["block_keys"])
    if "resolution" in out:
        res = [int(r) for r in out["resolution"]]
        if min(res) < 1 or int(np.prod(res, dtype=object)) > MAX_DENSE_VOXELS:
            raise DataError(path, f"resolution: {res}, not 1..{MAX_DENSE_VOXELS} voxels in all")
        n = headers["tsdf_packed"][0][0]
        if n != int(np.prod(res)):
            raise DataError(path, f"tsdf_packed: {n} voxels where resolution {res} has {int(np.prod(res))}")
        if not np.all(np.isfinite(np.asarray(out["origin_m"], np.float64))):
            raise DataError(path, "origin_m: not finite")


def _check_pose(path: str, name: str, T: np.ndarray) -> None:
    T = np.asarray(T, np.float64)
    R = T[:3, :3]
    rigid = (np.all(np.isfinite(T)) and np.allclose(T[3], [0, 0, 0, 1], atol=1e-6)
             and np.allclose(R @ R.T, np.eye(3), atol=1e-4) and np.linalg.det(R) > 0)
    if not rigid:
        raise DataError(path, f"{name}: not a rigid 4x4 transform")


def _check_keys(path: str, keys: np.ndarray) -> None:
    if len(keys) == 0:
        return
    if np.abs(keys.astype(np.int64)).max() >= KEY_RANGE:
        raise DataError(path, f"block_keys: a block coordinate beyond +-{KEY_RANGE - 1}")
    if len(np.unique(keys, axis=0)) != len(keys):
        raise DataError(path, "block_keys: a block appears more than once")


def saved_map_kind(path: PathLike) -> Optional[str]:
    """'sparse' or 'dense' for a map file's metadata (read_map_file(path, arrays=False))."""
    meta = read_map_file(path, arrays=False)
    return str(meta["map"]) if "map" in meta else "dense"
