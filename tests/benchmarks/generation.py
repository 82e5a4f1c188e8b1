"""One way to time a generator for the generation benchmarks: a warm-up call, then ``rounds``
timed calls of ``batch`` grasps, wall time (pytest-benchmark) and this process's CPU time (which
stays meaningful on a machine shared with other jobs), recorded per grasp."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import torch


def shipped_or_random(default: Path, tmp_path_factory, save_random: Callable[[Path], Path]) -> Path:
    """The shipped checkpoint when present, else a randomly initialised one of the same size
    (``save_random(path)`` writes it): the cost is the network's, not the weights'."""
    if default.is_file():
        return default
    return save_random(tmp_path_factory.mktemp("bench") / "random.pt")


def bench_generation(benchmark, gen, hand, obj, batch: int, rounds: int, group: str, **timings: str):
    """Time ``gen.generate`` (one torch thread); ``timings`` name ``info`` keys (seconds per call)
    to report per grasp too, e.g. ``ik_ms_per_grasp="ik_s"``. Returns the last batch."""
    torch.set_num_threads(1)
    gen.prepare(hand, obj)
    gen.generate(hand, obj, batch, seed=0)  # warm-up
    cpu: list[float] = []

    def go():
        t = time.process_time()
        out = gen.generate(hand, obj, batch, seed=1)
        cpu.append(time.process_time() - t)
        return out

    benchmark.group = f"{group}, batch {batch}"
    out = benchmark.pedantic(go, rounds=rounds, iterations=1)
    assert out.q.shape == (batch, hand.dof)
    if benchmark.stats is not None:
        benchmark.extra_info.update(
            batch=batch, ms_per_grasp=round(1000 * benchmark.stats.stats.median / batch, 3),
            cpu_ms_per_grasp=round(1000 * sorted(cpu)[len(cpu) // 2] / batch, 3),
            **{name: round(1000 * out.info[key] / batch, 3) for name, key in timings.items()})
    return out
