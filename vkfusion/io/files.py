"""Writing output files so that no crash or interruption leaves a truncated one behind."""
from __future__ import annotations

import errno
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Union

PathLike = Union[str, "os.PathLike[str]"]


def temporary_path(path: Path) -> Path:
    """The name `atomic_output` writes `path` under: hidden, in the same folder, same suffix."""
    return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")


@contextmanager
def atomic_output(path: PathLike) -> Iterator[Path]:
    """Yield a temporary path next to `path` (same folder and suffix) to write instead of it.

    When the block completes the temporary file replaces `path` in one rename; when it raises
    (anything, a full disk or MemoryError included), the temporary file is removed and `path`
    keeps what it had. An OSError about the temporary file, or about no file (a write to a full
    disk: "No space left on device"), is re-raised naming `path`; a missing folder is reported
    as such.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(errno.ENOENT, f"cannot write: folder {path.parent} does not exist", str(path))
    tmp = temporary_path(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.errno is not None and exc.filename in (None, str(tmp), tmp):
            raise type(exc)(exc.errno, exc.strerror, str(path)) from None
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


MANIFEST = ".vkfusion-outputs"  # in an output folder: the names of the files vkfusion wrote there


def output_folder(path: PathLike) -> Path:
    """`path` as an existing folder (created with its parents); NotADirectoryError naming it when
    it, or a parent, is a file; an OSError naming the folder when it cannot be created."""
    folder = Path(path)
    for p in (folder, *folder.parents):
        if p.exists() and not p.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "exists and is not a folder", str(p))
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise type(exc)(exc.errno, f"cannot create the output folder: {exc.strerror}", str(folder)) from None
    return folder


def clear_earlier_outputs(folder: Path, names=()) -> list[str]:
    """Remove what vkfusion wrote into `folder` before (the files its MANIFEST names, and `names`),
    so that no stale file of an earlier run sits beside the new ones; files vkfusion did not write
    stay. Returns the names removed. A file that cannot be removed is left (its step's write
    reports it)."""
    manifest = folder / MANIFEST
    earlier = set(names)
    if manifest.is_file():
        earlier |= {n for n in manifest.read_text().split("\n") if n and "/" not in n and n not in (".", "..")}
    removed = []
    for name in sorted(earlier):
        path = folder / name
        if path.is_file() or path.is_symlink():
            try:
                path.unlink()
                removed.append(name)
            except OSError:
                pass
    manifest.unlink(missing_ok=True)
    return removed


def record_output(path: PathLike) -> None:
    """Add `path`'s name to its folder's MANIFEST (what clear_earlier_outputs removes next time)."""
    path = Path(path)
    with open(path.parent / MANIFEST, "a") as f:
        f.write(path.name + "\n")
