"""Benchmark: simulation throughput (trials/s) per base hand with 1 and 2 worker processes,
default protocol, on heuristic grasps of a 6 cm cylinder (grasps in contact, as in a real run).
Run with ``nox -s bench``; the figure is in the ``trials_per_s`` extra column."""

from __future__ import annotations

import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from ggn_bench.generators.heuristic import HeuristicGenerator
from ggn_bench.hands import load_hand
from ggn_bench.sim.sapien_eval import GraspEvaluator

TRIALS_PER_WORKER = 8


def _cylinder():
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=32)
    pts, _ = trimesh.sample.sample_surface(mesh, 1024, seed=0)
    return SimpleNamespace(name="cylinder", mesh=mesh, convex_parts=[mesh], points=np.asarray(pts))


def _grasps(name: str, n: int):
    hand, obj = load_hand(name), _cylinder()
    batch = HeuristicGenerator().generate(hand, obj, n, seed=0)
    return batch.q, batch.root_poses(hand)


def _simulate(name: str, q, root_T) -> int:
    import torch

    torch.set_num_threads(1)
    ev = GraspEvaluator(load_hand(name), _cylinder())
    return sum(r.success for r in ev.run(q, root_T))


@pytest.fixture(scope="module")
def pool():
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        list(ex.map(int, [0, 0]))  # start both workers before timing
        yield ex


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("name", ["barrett", "allegro", "shadow", "leap"])
def test_bench_sim_throughput(benchmark, pool, name, workers):
    n = TRIALS_PER_WORKER * workers
    q, root_T = _grasps(name, n)
    chunks = np.array_split(np.arange(n), workers)
    # warm up: each worker loads the hand and samples its surface points once, untimed
    list(pool.map(_simulate, [name] * 2, [q[:1]] * 2, [root_T[:1]] * 2))

    def go() -> float:
        t0 = time.perf_counter()
        if workers == 1:
            _simulate(name, q, root_T)
        else:
            list(pool.map(_simulate, [name] * workers, [q[c] for c in chunks], [root_T[c] for c in chunks]))
        return n / (time.perf_counter() - t0)

    benchmark.group = f"simulation, {workers} worker(s)"
    rate = benchmark.pedantic(go, rounds=1, iterations=1)
    benchmark.extra_info.update(hand=name, workers=workers, trials=n, trials_per_s=round(rate, 2))
    assert rate > 0
