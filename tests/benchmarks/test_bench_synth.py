"""Benchmark: grasp synthesis throughput per recipe and base hand, 2 worker processes.

A small version of ``ggn-bench data bench`` (``ggn_bench/data/bench.py``), which made the
table in docs/data.md: one CMapDataset and one GSO training object, 10 grasps each. The
figures are in the ``validated_per_min`` / ``pass_rate_pct`` extra columns, printed as a table
at the end of the run. Run with ``nox -s bench`` or
``pytest tests/benchmarks/test_bench_synth.py --benchmark-enable``. The issue's targets (2 workers,
validated grasps per minute: Allegro >= 300, Shadow >= 200, Barrett >= 150) are measured on
more objects by ``ggn-bench data bench``; two objects leave one worker idle at the end.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from ggn_bench.data.bench import bench, prepare
from ggn_bench.objects import resolve_object_set

PER_OBJECT = 10


@pytest.fixture(scope="module")
def objects(shared_data: Path) -> list[str]:
    names = resolve_object_set("cmap-train:1,gso-train:1")
    prepare(names)
    return names


CASES = [("fast", "barrett"), ("fast", "allegro"), ("fast", "shadow"), ("dexgraspnet", "allegro")]


@pytest.mark.parametrize("recipe,hand", CASES)
def test_bench_synth_throughput(benchmark, tmp_path, objects, hand, recipe):
    def go():
        return bench(recipe, hand, objects, PER_OBJECT, 2, tmp_path / f"run-{time.perf_counter_ns()}")

    benchmark.group = "synthesis, 2 workers"
    row = benchmark.pedantic(go, rounds=1, iterations=1)
    benchmark.extra_info.update({k: row[k] for k in ("hand", "recipe", "kept", "validated_per_min",
                                                     "candidates_per_min", "pass_rate_pct")})
    assert row["kept"] > 0
