"""open(path): pick the loader for a folder, recording file or pseudo-path."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, Optional, Union

from ..errors import DataError
from .base import DataLoader
from .frame_folder import has_frame_files

LOOKED_FOR = ("rgb.txt/depth.txt (TUM)", "frame-NNNNNN.depth.png (7-Scenes; SUN3D when the folder or its parent "
              "is named *sun3d*; --format sun3d otherwise)", "depth/ + pose.txt (ICL-NUIM)",
              "depth/ + color/ (Redwood)", "results/ or cam_params.json (Replica)", ".bag/.db3 (RealSense)",
              "'synthetic[:key=value,...]'", "'realsense' (live camera)")


def _trajectory(text: str) -> str:
    from ..synthetic.trajectory import TRAJECTORIES

    if text not in TRAJECTORIES:
        raise ValueError
    return text


def _noise(text: str) -> Any:
    if text not in ("on", "off"):
        raise ValueError
    from ..synthetic import NoiseModel

    return NoiseModel() if text == "on" else None


# spec key -> (SyntheticLoader keyword, parser, what the value must be)
SYNTHETIC_OPTIONS = {
    "frames": ("n_frames", int, "an integer"),
    "width": ("width", int, "an integer"),
    "height": ("height", int, "an integer"),
    "seed": ("seed", int, "an integer"),
    "fps": ("fps", float, "a number"),
    "trajectory": ("trajectory", _trajectory, "orbit or static"),
    "noise": ("noise", _noise, "on or off"),
}


def parse_synthetic(spec: str) -> Dict[str, Any]:
    """'synthetic:seed=3,frames=40' -> {'seed': 3, 'n_frames': 40} (keys and values of
    SYNTHETIC_OPTIONS); DataError naming the spec for an unknown key or a value of the wrong kind."""
    _, _, rest = spec.partition(":")
    options: Dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key:
            raise DataError(spec, f"bad synthetic option {item!r}; expected key=value")
        if key not in SYNTHETIC_OPTIONS:
            raise DataError(spec, f"unknown synthetic option {key!r}; known: {', '.join(SYNTHETIC_OPTIONS)}")
        name, parse, kind = SYNTHETIC_OPTIONS[key]
        try:
            options[name] = parse(value)
        except ValueError:
            raise DataError(spec, f"synthetic option {key} must be {kind}, got {value!r}") from None
    return options


def _is_realsense_recording(path: Path) -> bool:
    if path.is_file():
        return path.suffix.lower() in (".bag", ".db3")
    return path.is_dir() and any(path.glob("*.db3"))


FORMATS = ("tum", "7scenes", "sun3d", "icl-nuim", "redwood", "replica", "realsense")


def _format_of(path: Path) -> Optional[str]:
    """Format name of an existing folder or recording, None when none fits."""
    if _is_realsense_recording(path):
        return "realsense"
    if not path.is_dir():
        return None
    names = {p.name for p in path.iterdir()}
    if "depth.txt" in names or "rgb.txt" in names:
        return "tum"
    if has_frame_files(path):
        return "sun3d" if any("sun3d" in p.name.lower() for p in (path, path.resolve().parent)) else "7scenes"
    if "depth" in names and "pose.txt" in names:
        return "icl-nuim"
    if "depth" in names and ("color" in names or "trajectory.log" in names or "camera_primesense.json" in names):
        return "redwood"
    if "results" in names or "cam_params.json" in names:
        return "replica"
    return None


def detect_format(path: Path) -> str:
    """Format name (tum, 7scenes, sun3d, icl-nuim, redwood, replica, realsense) of an existing path.

    DataError when none fits; for a folder whose subfolders are sequences, the message lists them.
    """
    fmt = _format_of(path)
    if fmt is not None:
        return fmt
    if not path.is_dir():
        raise DataError(path, f"unknown format: not a folder or a .bag/.db3 recording (looked for {'; '.join(LOOKED_FOR)})")
    sequences = sorted((p.name, f) for p in path.iterdir() if p.is_dir() and (f := _format_of(p)) is not None)
    if sequences:
        listed = ", ".join(f"{name} ({fmt})" for name, fmt in sequences)
        raise DataError(path, f"a folder of {len(sequences)} sequence{'s' * (len(sequences) > 1)}, not one: {listed}; "
                              f"give one of them, e.g. {path / sequences[0][0]}")
    raise DataError(path, f"unknown format (looked for {'; '.join(LOOKED_FOR)})")


def open(path: Union[str, "os.PathLike[str]"], format: Optional[str] = None,  # noqa: A001, A002
         **overrides: Any) -> DataLoader:
    """The loader for `path`, constructed with `overrides` (loader options, e.g. max_frames=10).

    `path`: a data set folder, a RealSense .bag/.db3 recording, 'realsense' for a live camera,
    or 'synthetic' / 'synthetic:seed=3,frames=40' for SyntheticLoader. format: one of FORMATS to
    read `path` as, instead of detecting it. DataError when the path is missing or its format
    unknown (the message lists what was looked for); ValueError for a format not in FORMATS.
    """
    if format is not None and format not in FORMATS:
        raise ValueError(f"unknown format {format!r}; known: {', '.join(FORMATS)}")
    text = os.fspath(path)
    if text == "synthetic" or text.startswith("synthetic:"):
        from .synthetic import SyntheticLoader

        return SyntheticLoader(**{**parse_synthetic(text), **overrides})
    if text == "realsense":
        from .realsense import RealSenseLoader

        return RealSenseLoader(None, **overrides)
    p = Path(text)
    if not p.exists():
        raise DataError(p, "no such file or folder")
    return _construct(format or detect_format(p), p, overrides)


def _construct(fmt: str, path: Path, overrides: Dict[str, Any]) -> DataLoader:
    if fmt == "realsense":
        from .realsense import RealSenseLoader as cls
    elif fmt == "tum":
        from .tum import TUMLoader as cls
    elif fmt == "7scenes":
        from .seven_scenes import SevenScenesLoader as cls
    elif fmt == "sun3d":
        from .sun3d import SUN3DLoader as cls
    elif fmt == "icl-nuim":
        from .icl_nuim import ICLNUIMLoader as cls
    elif fmt == "redwood":
        from .redwood import RedwoodLoader as cls
    else:
        from .replica import ReplicaLoader as cls
    return cls(path, **overrides)
