"""Benchmark: DRO-Grasp generation (ms per grasp at batch 1 and 25, upstream's split) on Allegro,
network, multilateration, per-link Kabsch and IK included.

Run: ``pytest tests/benchmarks/test_bench_dro.py --benchmark-enable`` (one torch thread).
The shipped checkpoint is used when present, else a randomly initialised CPU-budget network of the
same size: the network's cost is the same, the IK's may differ (it stops when converged, and the
predicted targets decide when), so compare figures of the same checkpoint."""

from __future__ import annotations

import pytest

from baselines.dro_grasp.checkpoint import DEFAULT_CHECKPOINT, save_checkpoint
from baselines.dro_grasp.config import cpu_budget
from baselines.dro_grasp.generator import DROGraspGenerator
from baselines.dro_grasp.network import build_model
from ggn_bench.hands import load_hand
from tests.benchmarks.generation import bench_generation, shipped_or_random
from tests.synthetic import point_object


@pytest.fixture(scope="module")
def checkpoint_path(tmp_path_factory):
    return shipped_or_random(DEFAULT_CHECKPOINT, tmp_path_factory, lambda path: save_checkpoint(
        path, build_model(cpu_budget(), seed=0), budget="cpu", hands={}, data_hash="none", step=0))


@pytest.mark.parametrize("batch", [1, 25])
def test_bench_dro_generate(benchmark, checkpoint_path, batch):
    gen = DROGraspGenerator(checkpoint=str(checkpoint_path), batch=25)
    bench_generation(benchmark, gen, load_hand("allegro"), point_object("sphere", "sphere"), batch,
                     rounds=5 if batch == 1 else 2, group="dro_grasp generate",
                     network_ms_per_grasp="network_s", ik_ms_per_grasp="ik_s")
