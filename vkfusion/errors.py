"""Errors and warnings for bad input data (loaders, trajectory I/O, evaluation), and their one-line form."""
from __future__ import annotations

import os
from typing import Optional, Union

PathLike = Union[str, "os.PathLike[str]"]


class DataError(ValueError):
    """Bad input data: a missing, unreadable or malformed file or folder.

    path: the offending file or folder as a str, or None when no single file is to blame.
    problem: one-line description of what is wrong.
    str(error) is "{path}: {problem}", or just the problem when path is None.
    """

    def __init__(self, path: Optional[PathLike], problem: str) -> None:
        self.path = None if path is None else os.fspath(path)
        self.problem = str(problem)
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return self.problem if self.path is None else f"{self.path}: {self.problem}"

    def __reduce__(self):
        return (type(self), (self.path, self.problem))


class DataWarning(UserWarning):
    """Data that loads but looks implausible (e.g. a depth scale giving a 50 m median depth)."""


def error_line(exc: BaseException) -> str:
    """One line for an error: an OSError names its path (and the second one of a rename) and
    what is wrong, without the errno prefix; anything else is its message on one line."""
    if isinstance(exc, OSError) and exc.filename is not None:
        where = f"{exc.filename} -> {exc.filename2}" if exc.filename2 is not None else f"{exc.filename}"
        return f"{where}: {exc.strerror or exc}"
    return " ".join(str(exc).split())
