"""Progress events from inside a job, for both executors (``grid.WorkerPool``, ``ray_executor``).

A job calls ``send_event``; where it goes is set by whoever runs the job: a pool worker's
initializer points it at the parent's queue, an inline job or a Ray task at a callback or queue
for the job's duration (``events_to``). Its own module so that neither executor imports the other.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

Event = dict[str, Any]

_SINK: Any = None  # a queue (``put``) or a callback; None: nobody listens


def send_event(event: Event) -> None:
    """Report progress from inside a job (a no-op where nobody listens)."""
    if _SINK is None:
        return
    if callable(_SINK):
        _SINK(event)
    else:
        _SINK.put(event)


def set_sink(sink: Any) -> None:
    """Where this process's events go from now on (a worker's initializer)."""
    global _SINK
    _SINK = sink


@contextlib.contextmanager
def events_to(sink: Any) -> Iterator[None]:
    """Events go to ``sink`` inside the block, and where they went before after it."""
    global _SINK
    before, _SINK = _SINK, sink
    try:
        yield
    finally:
        _SINK = before
