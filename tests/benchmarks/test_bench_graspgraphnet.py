"""Benchmarks: GraspGraphNet generation (ms per grasp at batch 1 and 100 for K = 1, 3, 10 on
Allegro, object encoding included; K = 3 also with contact refinement) and training throughput
(samples/s, fp32 and bf16).

Run: ``pytest tests/benchmarks/test_bench_graspgraphnet.py --benchmark-enable`` (one torch thread).
``ms_per_grasp`` is wall time; ``cpu_ms_per_grasp`` is this process's CPU time, which stays
meaningful on a machine shared with other jobs. The shipped checkpoint is used when present,
else a randomly initialised one (same cost)."""

from __future__ import annotations

import time

import pandas as pd
import pytest
import torch
import trimesh

from ggn_bench.data.training_set import TrainingSet
from ggn_bench.graspgraphnet import checkpoint as ckpt
from ggn_bench.graspgraphnet.config import TrainConfig
from ggn_bench.graspgraphnet.generator import GraspGraphNetGenerator
from ggn_bench.graspgraphnet.model import GraspGraphNet
from ggn_bench.graspgraphnet.train import Trainer
from ggn_bench.hands import load_hand
from tests.benchmarks.generation import bench_generation
from tests.graspgraphnet.conftest import synthetic_grasps
from tests.synthetic import point_object


@pytest.fixture(scope="module")
def checkpoint_path(tmp_path_factory):
    if ckpt.DEFAULT_CHECKPOINT.is_file():
        return ckpt.DEFAULT_CHECKPOINT
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("bench") / "random.pt"
    return ckpt.save_checkpoint(path, GraspGraphNet(), hands={"allegro": ""}, data_hash="none", step=0)


@pytest.mark.parametrize("batch", [1, 100])
@pytest.mark.parametrize("steps,refine", [(1, False), (3, False), (10, False), (3, True)],
                         ids=["K1", "K3", "K10", "K3-refine"])
def test_bench_generate(benchmark, checkpoint_path, steps, refine, batch):
    torch.set_num_threads(1)
    hand, obj = load_hand("allegro"), point_object("sphere", "sphere", n=1024)
    obj.convex_parts = [trimesh.creation.icosphere(subdivisions=3, radius=0.04)]  # for the refinement's SDF
    gen = GraspGraphNetGenerator(checkpoint=str(checkpoint_path), steps=steps, refine=refine)
    bench_generation(benchmark, gen, hand, obj, batch, rounds=10 if batch == 1 else 3,
                     group="graspgraphnet generate")
    if benchmark.stats is not None:
        benchmark.extra_info.update(hand="allegro", K=steps, refine=refine)


@pytest.mark.parametrize("bf16", [False, True], ids=["fp32", "bf16"])
def test_bench_training_samples_per_s(benchmark, tmp_path, bf16):
    torch.set_num_threads(1)
    hands = {"allegro": load_hand("allegro")}
    objs = {f"o{i}": point_object(f"o{i}", "sphere" if i % 2 else "box", 0.03 + 0.004 * i, n=1024, seed=i)
            for i in range(8)}
    df = pd.concat([synthetic_grasps(hands["allegro"], o, 64, i) for i, o in enumerate(objs.values())])
    cfg = TrainConfig(data=(), hands=("allegro",), out=str(tmp_path), steps=100, objects_per_batch=8,
                      grasps_per_object=32, bf16=bf16)
    trainer = Trainer(cfg, TrainingSet.from_frame(df, load=objs.__getitem__), hands)
    trainer.train_step()  # warm-up
    cpu: list[float] = []

    def go():
        t = time.process_time()
        n = trainer.train_step()["samples"]
        cpu.append(time.process_time() - t)
        return n

    benchmark.group = "graspgraphnet training step (8 objects x 32 grasps, allegro)"
    n = benchmark.pedantic(go, rounds=4, iterations=1)
    assert n == 256
    if benchmark.stats is not None:
        benchmark.extra_info.update(
            precision="bf16" if bf16 else "fp32", samples=n,
            samples_per_s=round(n / benchmark.stats.stats.median, 1),
            cpu_samples_per_s=round(n / sorted(cpu)[len(cpu) // 2], 1))
