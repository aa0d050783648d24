"""Progress reporting for long runs: a one-line bar on a terminal, plain log lines otherwise."""
from __future__ import annotations

import sys
import time
from typing import Optional, TextIO


class Progress:
    """Shows frames done, fps and tracking state.

    total: number of frames when known. stream: where to write (stderr by default).
    On a TTY the line is redrawn in place; elsewhere one line is printed every `every` frames.
    """

    def __init__(self, total: Optional[int], stream: Optional[TextIO] = None, every: int = 50) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.every = every
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.done = 0

    def fps(self) -> float:
        elapsed = time.perf_counter() - self.start
        return self.done / elapsed if elapsed > 0 else 0.0

    def update(self, state: str, lost: int) -> None:
        self.done += 1
        text = f"{self.done}{'/' + str(self.total) if self.total else ''} frames  {self.fps():5.1f} fps  {state}  lost {lost}"
        if self.tty:
            bar = ""
            if self.total:
                filled = int(30 * self.done / self.total)
                bar = "[" + "#" * filled + "." * (30 - filled) + "] "
            self.stream.write("\r" + bar + text + "\033[K")
            self.stream.flush()
        elif self.done % self.every == 0 or (self.total and self.done == self.total):
            self.stream.write(text + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
