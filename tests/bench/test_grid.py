"""bench.grid.WorkerPool, the executor of both grids: the same results inline and in workers,
events from inside a job reach the parent, Ctrl-C is reported, not raised."""

from __future__ import annotations

import os

import pytest

from ggn_bench.bench.events import send_event
from ggn_bench.bench.grid import WorkerPool


def square_and_report(x: int) -> tuple[int, int]:
    send_event({"event": "job", "x": x})
    return x * x, os.getpid()


@pytest.mark.parametrize("workers", [1, 2])
def test_jobs_run_and_their_events_reach_the_parent(workers):
    events: list[dict] = []
    with WorkerPool(workers, events.append) as pool:
        futures = [pool.submit(square_and_report, x) for x in range(5)]
        results = [f.result() for f in futures]
    assert [r for r, _ in results] == [0, 1, 4, 9, 16]
    assert sorted(e["x"] for e in events) == [0, 1, 2, 3, 4]
    pids = {pid for _, pid in results}
    assert (pids == {os.getpid()}) if workers == 1 else (os.getpid() not in pids)
    assert not pool.interrupted


def test_an_exception_goes_to_the_future_and_events_stop_inline():
    events: list[dict] = []
    with WorkerPool(1, events.append) as pool:
        fut = pool.submit(int, "not a number")
    with pytest.raises(ValueError):
        fut.result()
    send_event({"event": "after"})  # outside a job nobody listens: no error, nothing recorded
    assert events == []


def test_ctrl_c_is_reported_not_raised():
    with WorkerPool(1) as pool:
        raise KeyboardInterrupt
    assert pool.interrupted
