"""Progress reporting for long runs: a one-line bar on a terminal, plain log lines otherwise."""
from __future__ import annotations

import sys
import time
from typing import Callable, Optional, TextIO


def clock(seconds: float) -> str:
    """'0:07', '12:34' or '1:02:03' for a duration in seconds."""
    s = int(round(seconds))
    h, m = s // 3600, s // 60 % 60
    return f"{h}:{m:02d}:{s % 60:02d}" if h else f"{m}:{s % 60:02d}"


class Progress:
    """Shows frames done, fps, elapsed time, the time left (when the total is known) and tracking.

    total: number of frames when known. stream: where to write (stderr by default). On a TTY the
    line is redrawn in place; elsewhere one line is printed every `every_s` seconds and at the end.
    now: the clock (seconds; tests pass their own).
    """

    def __init__(self, total: Optional[int], stream: Optional[TextIO] = None, every_s: float = 5.0,
                 now: Callable[[], float] = time.perf_counter) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.every_s = every_s
        self.now = now
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = now()
        self.last_line = self.start
        self.done = 0

    def fps(self) -> float:
        elapsed = self.now() - self.start
        return self.done / elapsed if elapsed > 0 else 0.0

    def text(self, state: str, lost: int) -> str:
        elapsed, fps = self.now() - self.start, self.fps()
        line = f"{self.done}{'/' + str(self.total) if self.total else ''} frames  {fps:5.1f} fps  {clock(elapsed)}"
        if self.total and fps > 0:
            line += f"  {clock((self.total - self.done) / fps)} left"
        return line + f"  last frame {state}, {lost} lost"

    def update(self, state: str, lost: int) -> None:
        self.done += 1
        bar = ""
        if self.tty and self.total:
            filled = int(30 * self.done / self.total)
            bar = "[" + "#" * filled + "." * (30 - filled) + "] "
        self._show(bar + self.text(state, lost), bool(self.total and self.done == self.total))

    def refusing(self, done: int, total: int) -> None:
        """A loop closed and the map is being re-fused: done of total frames (KinectFusion.on_refuse)."""
        self._show(f"re-fusing the map after a loop closure: {done}/{total} frames", done == total)

    def _show(self, text: str, last: bool) -> None:
        """Redraws the line on a TTY; elsewhere prints it every `every_s` seconds and when `last`."""
        if self.tty:
            self.stream.write("\r" + text + "\033[K")
            self.stream.flush()
            return
        now = self.now()
        if now - self.last_line >= self.every_s or last:
            self.last_line = now
            self.stream.write(text + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
