"""Benchmark: TRO-Grasp generation (ms per grasp at batch 1 and 25) on Allegro: the VQ-VAE
patches, 20 DDIM steps of the graph denoiser and the LM IK (64 iterations) included.

Run: ``pytest tests/benchmarks/test_bench_tro.py --benchmark-enable`` (one torch thread).
``cpu_ms_per_grasp`` is this process's CPU time, meaningful on a machine shared with other jobs.
The shipped checkpoint is used when present, else a randomly initialised CPU-budget network of the
same size: the cost does not depend on the weights (fixed DDIM and IK iteration counts)."""

from __future__ import annotations

import time

import pytest
import torch

from baselines.tro_grasp.checkpoint import DEFAULT_CHECKPOINT, save_checkpoint
from baselines.tro_grasp.config import cpu_budget
from baselines.tro_grasp.generator import TROGraspGenerator
from baselines.tro_grasp.network import build_model
from ggn_bench.hands import load_hand
from tests.baselines.test_dro_training import point_object


@pytest.fixture(scope="module")
def checkpoint_path(tmp_path_factory):
    if DEFAULT_CHECKPOINT.is_file():
        return DEFAULT_CHECKPOINT
    path = tmp_path_factory.mktemp("bench") / "random.pt"
    return save_checkpoint(path, build_model(cpu_budget(), seed=0), budget="cpu", hands={}, data_hash="none", step=0)


@pytest.mark.parametrize("batch", [1, 25])
def test_bench_tro_generate(benchmark, checkpoint_path, batch):
    torch.set_num_threads(1)
    hand, obj = load_hand("allegro"), point_object("sphere", "sphere")
    gen = TROGraspGenerator(checkpoint=str(checkpoint_path), batch=25)
    gen.prepare(hand, obj)
    gen.generate(hand, obj, batch, seed=0)  # warm-up
    cpu: list[float] = []

    def go():
        t = time.process_time()
        out = gen.generate(hand, obj, batch, seed=1)
        cpu.append(time.process_time() - t)
        return out

    benchmark.group = f"tro_grasp generate, batch {batch}"
    out = benchmark.pedantic(go, rounds=3 if batch == 1 else 2, iterations=1)
    assert out.q.shape == (batch, hand.dof)
    if benchmark.stats is not None:
        benchmark.extra_info.update(
            ms_per_grasp=round(1000 * benchmark.stats.stats.median / batch, 2),
            cpu_ms_per_grasp=round(1000 * sorted(cpu)[len(cpu) // 2] / batch, 2),
            diffusion_ms_per_grasp=round(1000 * out.info["diffusion_s"] / batch, 2),
            ik_ms_per_grasp=round(1000 * out.info["ik_s"] / batch, 2))
