"""Benchmark: grasp synthesis throughput per base hand, 1 and 2 worker processes.

Candidates/min counts optimised candidates, validated/min the grasps kept (protocol success,
penetration <= 5 mm), both over the wall time of ``run_synthesis`` (worker start-up included;
object processing and SDF caching excluded: done once per object before timing). With two
workers each process synthesizes its own object. Run with ``nox -s bench`` or
``pytest tests/bench/test_bench_synth.py --benchmark-enable``; the figures are in the
``candidates_per_min`` / ``validated_per_min`` extra columns. Target (issue): >= 200
validated grasps/min on 2 cores for Allegro.
"""

from __future__ import annotations

import time

import pytest

from ggn_bench.data.runner import SynthJob, run_synthesis
from ggn_bench.data.sdf import load_sdf
from ggn_bench.data.synth import SynthConfig
from ggn_bench.objects import load_object

OBJECTS = ("proc-train/box_000", "proc-train/cylinder_000")
PER_OBJECT = 40


@pytest.fixture(scope="module", autouse=True)
def _objects_cached():
    for name in OBJECTS:
        load_sdf(load_object(name))


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("hand", ["barrett", "allegro", "shadow"])
def test_bench_synth_throughput(benchmark, tmp_path, hand, workers):
    objects = OBJECTS[:workers]
    cfg = SynthConfig(per_object=PER_OBJECT, max_rounds=4)

    def go():
        out = tmp_path / f"run-{time.perf_counter_ns()}"
        t0 = time.perf_counter()
        s = run_synthesis(SynthJob(hands=(hand,), objects=objects, out=out, config=cfg, workers=workers))
        return s, time.perf_counter() - t0

    benchmark.group = f"synthesis, {workers} worker(s)"
    summary, seconds = benchmark.pedantic(go, rounds=1, iterations=1)
    minutes = seconds / 60
    judged = sum(r.filtered + r.simulated for r in summary.reports)
    validated = sum(r.validated for r in summary.reports)
    benchmark.extra_info.update(
        hand=hand, workers=workers, candidates=summary.candidates, kept=summary.kept,
        candidates_per_min=round(summary.candidates / minutes, 1),
        validated_per_min=round(summary.kept / minutes, 1),
        pass_rate_pct=round(100.0 * validated / max(judged, 1), 1),
        sim_s_per_trial=round(sum(r.simulate_s for r in summary.reports) / max(1, sum(r.simulated for r in summary.reports)), 3),
    )
    assert summary.kept > 0
