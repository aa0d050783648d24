"""FusionWorker threading: latest snapshot, pause, single steps, tasks while paused, errors."""
import threading
import time

import numpy as np

from vkfusion.frame import Frame
from vkfusion.fusion import TrackingResult
from vkfusion.viewer.worker import FusionWorker


class _Fusion:
    """Stands in for KinectFusion: process() takes 5 ms and records which thread ran it."""

    def __init__(self, fail_at=None):
        self.threads, self.fail_at = set(), fail_at

    def process(self, frame):
        self.threads.add(threading.get_ident())
        if frame.index == self.fail_at:
            raise RuntimeError("device lost")
        time.sleep(0.005)
        return TrackingResult(frame.index, 0.0, np.eye(4), True, "tracked")


def _frames(n):
    return (Frame(i, i / 30, np.zeros((2, 2), np.float32)) for i in range(n))


def _wait(predicate, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < end:
        time.sleep(0.005)
    return predicate()


def test_worker_fuses_on_its_own_thread_and_publishes_the_latest():
    fusion = _Fusion()
    worker = FusionWorker(fusion, _frames(20), lambda f, frame, r: {"index": frame.index})
    worker.start()
    assert _wait(lambda: worker.latest().finished)
    worker.stop()
    snap = worker.latest()
    assert snap.frames_done == 20 and snap.payload["index"] == 19 and snap.fps > 0
    assert fusion.threads and threading.get_ident() not in fusion.threads


def test_pause_step_and_tasks_while_paused():
    worker = FusionWorker(_Fusion(), _frames(50), lambda f, frame, r: {})
    worker.toggle_pause()
    worker.start()
    time.sleep(0.05)
    assert worker.latest().frames_done == 0
    worker.request_step()
    assert _wait(lambda: worker.latest().frames_done == 1)
    time.sleep(0.05)
    assert worker.latest().frames_done == 1
    worker.post(lambda fusion: {"message": "done"})
    assert _wait(lambda: worker.latest().payload.get("message") == "done")
    worker.stop()


def test_worker_error_is_reported_not_raised():
    worker = FusionWorker(_Fusion(fail_at=3), _frames(10), lambda f, frame, r: {})
    worker.start()
    assert _wait(lambda: worker.latest().finished)
    worker.stop()
    assert worker.latest().error == "RuntimeError: device lost" and worker.latest().frames_done == 3
