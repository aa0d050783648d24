"""Read frames ahead on a background thread so that decoding overlaps GPU work."""
from __future__ import annotations

import queue
import threading
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")
_END = object()


def prefetch(items: Iterable[T], ahead: int = 2) -> Iterator[T]:
    """Yield `items` in order while a daemon thread produces up to `ahead` of them in advance.

    An exception raised by the producer is re-raised here, at the item where it happened.
    Image decoding (Pillow, numpy) releases the GIL, so it runs while Vulkan work is waited on.
    """
    if ahead < 1:
        raise ValueError(f"ahead must be >= 1, got {ahead}")
    q: "queue.Queue" = queue.Queue(maxsize=ahead)
    stop = threading.Event()

    def produce() -> None:
        try:
            for item in items:
                while not stop.is_set():
                    try:
                        q.put((item, None), timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
        except BaseException as exc:  # re-raised in the consumer
            q.put((_END, exc))
            return
        q.put((_END, None))

    worker = threading.Thread(target=produce, name="vkfusion-prefetch", daemon=True)
    worker.start()
    try:
        while True:
            item, exc = q.get()
            if item is _END:
                if exc is not None:
                    raise exc
                return
            yield item
    finally:
        stop.set()
        worker.join(timeout=5.0)
