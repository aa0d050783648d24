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


def output_folder(path: PathLike) -> Path:
    """`path` as an existing folder (created with its parents); NotADirectoryError naming it when
    it, or a parent, is a file."""
    folder = Path(path)
    for p in (folder, *folder.parents):
        if p.exists() and not p.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "exists and is not a folder", str(p))
    folder.mkdir(parents=True, exist_ok=True)
    return folder
