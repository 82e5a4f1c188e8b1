"""The grid executor on Ray (``--executor ray``): the jobs of both grids as Ray tasks, on this
machine or on a cluster (``--ray-address``).

Same interface as ``grid.WorkerPool`` (``workers``, ``submit`` -> ``Future``, ``drain``,
``interrupted``, a context manager), so the run grid and the synthesis grid do not know which
one they drive. What stays as it is: the parent writes every result (workers never touch the
store), each job gets the seed it gets in a pool, one torch thread per task, the same
exception from a job that raises.

Progress: a job's ``send_event`` goes to a queue actor that ``drain`` empties into the
parent's callback. Returning the events with the result would be simpler, but a synthesis
pair reports after every round and may take minutes; the bar would stand still until it ends.
The actor is made only when somebody listens (the run grid's jobs send no events).

A worker that dies (killed, out of memory, its node lost) has its task retried once by Ray; a
second death fails the job with ``WorkerDied``, which the grids treat as a dead pool worker:
the run stops with the one-line message, every finished pair is kept, and the same command
resumes. Recording such a job as failed trials instead would store a failure of the machine as
a failure of the method.

``ray`` is an optional extra (``pip install -e '.[ray]'``) and is imported only here, lazily.
"""

from __future__ import annotations

import contextlib
import logging
import socket
import threading
from collections.abc import Callable
from concurrent.futures import CancelledError, Future
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ggn_bench.errors import GGNError

Event = dict[str, Any]
RETRIES = 1  # Ray re-runs a task whose worker died this many times before the job fails
INSTALL_HINT = "pip install -e '.[ray]'"


class WorkerDied(BrokenProcessPool, GGNError):
    """A job whose Ray worker died on every try: to the grids, a dead pool worker (``BrokenProcessPool``);
    to the CLI, one line (``GGNError``)."""


def import_ray() -> Any:
    """The ``ray`` module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise GGNError(f"--executor ray needs Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


def grid_job(events: Any, fn: Callable[..., Any], *args: Any) -> Any:
    """A job inside a Ray worker: one torch thread (as in a pool worker) and ``send_event`` to the queue.

    Ray hands numpy arguments over read-only (zero-copy from its object store); a pool worker
    gets writable ones, so the job gets writable copies, as there."""
    import numpy as np
    import torch

    from ggn_bench.bench.events import events_to

    torch.set_num_threads(1)
    args = tuple(np.array(a) if isinstance(a, np.ndarray) and not a.flags.writeable else a for a in args)
    with events_to(events):
        return fn(*args)


def check_reachable(address: str) -> None:
    """Refuse a ``HOST:PORT`` address where nothing listens; Ray would retry it for minutes."""
    host, _, port = address.split("://", 1)[-1].rpartition(":")
    if not host or not port.isdigit():  # "auto" and the like: Ray looks it up and says so at once
        return
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as exc:
        raise GGNError(f"--ray-address {address}: nothing answers there ({exc.strerror or exc}); "
                       f"is the cluster up (`ray start --head` on HOST)?") from None


def _describe(fn: Callable[..., Any], args: tuple) -> str:
    names = [a for a in args if isinstance(a, str)][:2]  # (hand, object) for both grids' jobs
    return f"{getattr(fn, '__name__', 'a job')}({', '.join(names)})"


class RayExecutor:
    """Jobs as Ray tasks (one CPU each); a context manager like ``grid.WorkerPool``.

    ``address`` None starts a local Ray instance for the run (all of this machine's CPUs) and
    shuts it down at the end; otherwise it connects to that cluster (``auto``, ``HOST:6379``).
    Where Ray is already initialised (a notebook, the tests) it uses that and leaves it running.
    ``workers`` is what the grids keep in flight (set it to the cluster's CPUs)."""

    def __init__(self, workers: int, emit: Callable[[Event], None] | None = None, *,
                 address: str | None = None) -> None:
        ray = import_ray()
        self.workers = max(1, workers)
        self.emit = emit or (lambda event: None)
        self.interrupted = False
        self._owned = not ray.is_initialized()
        if self._owned:
            if address is not None:
                check_reachable(address)
            try:
                ray.init(address=address, include_dashboard=False, logging_level=logging.WARNING)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = f"--ray-address {address}" if address else "a local Ray instance"
                raise GGNError(f"{where}: Ray did not start or connect: {exc}") from None
        self._remote = ray.remote(num_cpus=1, max_retries=RETRIES)(grid_job)
        self._queue: Any = None
        if emit is not None:
            from ray.util.queue import Queue

            self._queue = Queue(actor_options={"num_cpus": 0})  # takes no CPU from the jobs
        self._pending: dict[int, Any] = {}  # job id -> ObjectRef, until it settles (to cancel)
        self._lock = threading.Lock()
        self._next = 0

    def __enter__(self) -> RayExecutor:
        return self

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """``fn(*args)`` as a Ray task; the future gets its value or its own exception."""
        ref = self._remote.remote(self._queue, fn, *args)
        out: Future = Future()
        out.set_running_or_notify_cancel()
        with self._lock:
            key, self._next = self._next, self._next + 1
            self._pending[key] = ref
        what = _describe(fn, args)
        ref.future().add_done_callback(lambda done: self._settle(key, out, done, what))
        return out

    def _settle(self, key: int, out: Future, done: Future, what: str) -> None:
        ray = import_ray()
        with self._lock:
            self._pending.pop(key, None)
        try:
            out.set_result(done.result())
        except ray.exceptions.RayTaskError as exc:  # the job raised: hand on its own exception, as a pool does
            cause = getattr(exc, "cause", None)
            out.set_exception(cause if isinstance(cause, BaseException) else exc)
        except (ray.exceptions.TaskCancelledError, CancelledError):
            out.set_exception(CancelledError(what))
        except ray.exceptions.RayError as exc:  # the worker or its node died on every try
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            out.set_exception(WorkerDied(f"the Ray worker running {what} died {RETRIES + 1} times "
                                         f"({type(exc).__name__}: {first})"))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            out.set_exception(exc)

    def drain(self) -> None:
        """Hand the jobs' events to ``emit``."""
        if self._queue is None:
            return
        try:
            n = self._queue.qsize()
            events = self._queue.get_nowait_batch(n) if n else []
        except Exception:  # noqa: BLE001 - the queue actor is gone (Ray shutting down): no events to give
            return
        for event in events:
            self.emit(event)

    def __exit__(self, kind, exc, tb) -> bool:
        ray = import_ray()
        self.interrupted = kind is KeyboardInterrupt
        if kind is None:
            self.drain()
        else:  # Ctrl-C or an error: what is queued or running is abandoned, also on a cluster
            with self._lock:
                refs = list(self._pending.values())
            for ref in refs:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
        if self._queue is not None:
            with contextlib.suppress(Exception):
                self._queue.shutdown()
        if self._owned:
            ray.shutdown()
        return self.interrupted
