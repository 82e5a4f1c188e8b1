"""Benchmark: TRO-Grasp generation (ms per grasp at batch 1 and 25) on Allegro: the VQ-VAE
patches, 20 DDIM steps of the graph denoiser and the LM IK (64 iterations) included.

Run: ``pytest tests/benchmarks/test_bench_tro.py --benchmark-enable`` (one torch thread).
The shipped checkpoint is used when present, else a randomly initialised CPU-budget network of the
same size: the cost does not depend on the weights (fixed DDIM and IK iteration counts)."""

from __future__ import annotations

import pytest

from baselines.tro_grasp.checkpoint import DEFAULT_CHECKPOINT, save_checkpoint
from baselines.tro_grasp.config import cpu_budget
from baselines.tro_grasp.generator import TROGraspGenerator
from baselines.tro_grasp.network import build_model
from ggn_bench.hands import load_hand
from tests.benchmarks.generation import bench_generation, shipped_or_random
from tests.synthetic import point_object


@pytest.fixture(scope="module")
def checkpoint_path(tmp_path_factory):
    return shipped_or_random(DEFAULT_CHECKPOINT, tmp_path_factory, lambda path: save_checkpoint(
        path, build_model(cpu_budget(), seed=0), budget="cpu", hands={}, data_hash="none", step=0))


@pytest.mark.parametrize("batch", [1, 25])
def test_bench_tro_generate(benchmark, checkpoint_path, batch):
    gen = TROGraspGenerator(checkpoint=str(checkpoint_path), batch=25)
    bench_generation(benchmark, gen, load_hand("allegro"), point_object("sphere", "sphere"), batch,
                     rounds=3 if batch == 1 else 2, group="tro_grasp generate",
                     diffusion_ms_per_grasp="diffusion_s", ik_ms_per_grasp="ik_s")
