"""The executor both grids share: ``ggn-bench run`` (trials per pair) and ``data synth``
(grasps per pair).

``WorkerPool(workers)`` is the current process (``workers <= 1``: same results, easier to
debug and profile) or a spawn pool whose workers run one torch thread, ignore Ctrl-C (the
parent handles it and keeps what is written) and die with the parent (a killed runner leaves
no orphan simulating on). Jobs may send progress events (``bench.events.send_event``); the parent
drains them into its callback (``bench.events``). Resume is the caller's: each grid skips the pairs its store
already has, and writes a pair atomically when it ends.

``make_executor(name, ...)`` picks the executor by name: ``process`` (this pool) or ``ray``
(``bench.ray_executor``: the same interface on Ray tasks, here or on a cluster).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing as mp
import os
import queue as queue_mod
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Protocol

from ggn_bench.bench.events import Event, events_to, set_sink
from ggn_bench.errors import GGNError

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """End this worker when the runner that started it dies (kill -9, SIGTERM, a crash).

    A pool's workers are re-parented to PID 1 and would otherwise finish their job and stay
    idle for ever. Linux delivers SIGKILL at once (``PR_SET_PDEATHSIG``); elsewhere, and as a
    backstop, a daemon thread exits the process when the parent is gone."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # died before the line above took effect
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_init(parent_pid: int, events: Any) -> None:
    import torch

    exit_with_parent(parent_pid)
    torch.set_num_threads(1)  # one process per core: intra-op threads only fight the simulator
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    set_sink(events)


class WorkerPool:
    """Jobs in worker processes, or in this process when ``workers <= 1``; a context manager.

    Leaving the ``with`` block normally waits for the workers; leaving it by Ctrl-C
    (``KeyboardInterrupt``) cancels what is queued and does not wait, and sets ``interrupted``
    (the exception is swallowed: the grid reports a partial run, as everything written is kept).
    """

    def __init__(self, workers: int, emit: Callable[[Event], None] | None = None, *,
                 one_thread_inline: bool = False) -> None:
        self.workers = max(1, workers)
        self.one_thread_inline = one_thread_inline  # torch at one thread in this process too, as in a worker
        self.emit = emit or (lambda event: None)
        self.interrupted = False
        self._queue: Any = None
        self._threads: int | None = None
        self._pool: ProcessPoolExecutor | None = None
        if self.workers > 1:
            ctx = mp.get_context("spawn")
            if emit is not None:  # a plain queue, inherited by the workers: no manager process to outlive us
                self._queue = ctx.Queue()
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_worker_init,
                                             initargs=(os.getpid(), self._queue))

    def __enter__(self) -> WorkerPool:
        if self._pool is None and self.one_thread_inline:
            import torch

            self._threads = torch.get_num_threads()
            torch.set_num_threads(1)
        return self

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """``fn(*args)`` as a future; in this process it runs now (its exception goes to the future)."""
        if self._pool is not None:
            return self._pool.submit(fn, *args)
        fut: Future = Future()
        with events_to(self.emit):
            try:
                fut.set_result(fn(*args))
            except BaseException as exc:  # noqa: BLE001 - delivered through the future
                fut.set_exception(exc)
        return fut

    def drain(self) -> None:
        """Hand the workers' events to ``emit``."""
        while self._queue is not None:
            try:
                self.emit(self._queue.get_nowait())
            except (queue_mod.Empty, OSError, EOFError):
                return

    def __exit__(self, kind, exc, tb) -> bool:
        self.interrupted = kind is KeyboardInterrupt
        if self._pool is not None:
            self._pool.shutdown(wait=not self.interrupted, cancel_futures=True)
            if not self.interrupted:
                self.drain()
        if self._queue is not None:
            self._queue.close()
        if self._threads is not None:
            import torch

            torch.set_num_threads(self._threads)
        return self.interrupted


# ---- choosing the executor -------------------------------------------------------------------------
EXECUTORS = ("process", "ray")


class Executor(Protocol):
    """What both grids use of an executor: ``WorkerPool`` and ``ray_executor.RayExecutor``."""

    workers: int
    interrupted: bool

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future: ...
    def drain(self) -> None: ...
    def __enter__(self) -> Executor: ...
    def __exit__(self, kind, exc, tb) -> bool: ...


def check_executor(name: str, address: str | None = None) -> None:
    """Refuse an unknown executor, an address without Ray, or Ray not installed, before anything runs."""
    if name not in EXECUTORS:
        raise GGNError(f"--executor '{name}': unknown; choose one of {', '.join(EXECUTORS)}")
    if address is not None and name != "ray":
        raise GGNError("--ray-address applies to --executor ray only")
    if name == "ray":
        from ggn_bench.bench.ray_executor import check_reachable, import_ray

        import_ray()
        if address is not None:
            check_reachable(address)


def make_executor(name: str, workers: int, emit: Callable[[Event], None] | None = None, *,
                  one_thread_inline: bool = False, address: str | None = None) -> Executor:
    """The executor called ``name``; the grids call only this, so they never know which it is."""
    check_executor(name, address)
    if name == "ray":
        from ggn_bench.bench.ray_executor import RayExecutor

        return RayExecutor(workers, emit, address=address)
    return WorkerPool(workers, emit, one_thread_inline=one_thread_inline)
