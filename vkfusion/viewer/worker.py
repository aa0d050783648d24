"""FusionWorker: fuses frames on its own thread and publishes the latest result under a lock.

The GL thread never waits for fusion: it draws `worker.latest()` (the last finished frame) at its
own pace. All Vulkan work (process, render, raycast, mesh extraction) happens on the worker
thread; other threads hand it work with `post(fn)`. The native Vulkan waits release the GIL, so
the GL thread keeps running while the GPU works.
"""
from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Optional

from ..fusion import KinectFusion, TrackingResult
from ..frame import Frame

log = logging.getLogger("vkfusion.viewer")
AfterFrame = Callable[[KinectFusion, Frame, TrackingResult], dict]


@dataclass
class Snapshot:
    """What the GL thread draws. frame/result: the last fused frame (None before the first);
    payload: what `after_frame` / posted tasks produced (images, particles ...); fps: fused frames
    per second over the last 10 frames; frames_done: frames fused so far; finished: the source
    ran out; error: a one-line message when the worker died."""

    frame: Optional[Frame] = None
    result: Optional[TrackingResult] = None
    payload: dict = field(default_factory=dict)
    fps: float = 0.0
    frames_done: int = 0
    finished: bool = False
    error: Optional[str] = None
    version: int = 0


class FusionWorker:
    """Drives `fusion` over `frames` (an iterator of Frame).

    after_frame(fusion, frame, result) -> dict runs on the worker thread after each fused frame;
    its dict becomes the snapshot payload. Threaded use: start(), pause/step/post, stop().
    Synchronous use (headless): step_once() fuses one frame in the calling thread.
    """

    def __init__(self, fusion: KinectFusion, frames: Iterator[Frame], after_frame: AfterFrame) -> None:
        self.fusion = fusion
        self._frames = iter(frames)
        self._after = after_frame
        self._lock = threading.Lock()
        self._tasks: "queue.Queue[Callable[[KinectFusion], Optional[dict]]]" = queue.Queue()
        self._snap = Snapshot()
        self._stamps: list[float] = []
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.paused = False
        self._steps = 0

    # -- shared state ------------------------------------------------------------------------
    def latest(self) -> Snapshot:
        """The last published snapshot (treat as read-only)."""
        with self._lock:
            return self._snap

    def _publish(self, **changes: Any) -> None:
        with self._lock:
            payload = {**self._snap.payload, **changes.pop("payload", {})}
            self._snap = Snapshot(**{**self._snap.__dict__, **changes, "payload": payload,
                                     "version": self._snap.version + 1})

    def post(self, task: Callable[[KinectFusion], Optional[dict]]) -> None:
        """Run task(fusion) on the worker thread (or at the next step_once); a returned dict is
        merged into the payload."""
        self._tasks.put(task)
        self._wake.set()

    def toggle_pause(self) -> None:
        self.paused = not self.paused
        self._wake.set()

    def request_step(self) -> None:
        """Fuse exactly one more frame (while paused)."""
        self._steps += 1
        self._wake.set()

    # -- the work ----------------------------------------------------------------------------
    def run_tasks(self) -> None:
        """Run every posted task now (worker thread only)."""
        while True:
            try:
                task = self._tasks.get_nowait()
            except queue.Empty:
                return
            try:
                out = task(self.fusion)
            except (OSError, ValueError) as exc:  # a failed save must not stop fusion
                out = {"message": f"failed: {exc}"}
            if out:
                self._publish(payload=out)

    def step_once(self) -> bool:
        """Fuse the next frame and publish it; False when the source is exhausted."""
        self.run_tasks()
        frame = next(self._frames, None)
        if frame is None:
            self._publish(finished=True)
            return False
        result = self.fusion.process(frame)
        payload = self._after(self.fusion, frame, result)
        self._stamps = (self._stamps + [time.perf_counter()])[-10:]
        span = self._stamps[-1] - self._stamps[0]
        fps = (len(self._stamps) - 1) / span if span > 0 else 0.0
        self._publish(frame=frame, result=result, payload=payload, fps=fps,
                      frames_done=self._snap.frames_done + 1)
        return True

    def _loop(self) -> None:
        try:
            while not self._stop.is_set():
                self.run_tasks()
                if self._snap.finished or (self.paused and self._steps == 0):
                    self._wake.wait(0.05)
                    self._wake.clear()
                    continue
                self._steps = max(0, self._steps - 1)
                self.step_once()
        except Exception as exc:  # the GL thread shows it; the app then exits with status 1
            log.exception("fusion worker failed")
            self._publish(error=f"{type(exc).__name__}: {exc}", finished=True)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="vkfusion-fusion", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
