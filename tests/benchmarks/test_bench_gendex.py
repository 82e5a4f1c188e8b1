"""Benchmark: GenDexGrasp generation (s per grasp at batch 1 and 10) on allegro_wo_f2 with the
default search (``search=fast``: 100 Adam iterations of 32 particles per grasp, the contact energy
on 512 of the map's 2048 points with its aligned argmin searched every 16th iteration, the SDF
penetration energy; docs/baselines.md, GenDexGrasp, "Search on a CPU"), the CVAE map included.

Run: ``pytest tests/benchmarks/test_bench_gendex.py --benchmark-enable`` (one torch thread).
The shipped checkpoint is used when present, else a random upstream-size CVAE (an upstream-layout
state dict): the search's cost does not depend on the map's values (a fixed iteration count and
dense pair searches), so the figures hold for a trained map.  ``search_ms_per_grasp`` is the
search alone, ``cpu_ms_per_grasp`` this process's CPU time (meaningful on a shared machine)."""

from __future__ import annotations

import pytest
import torch

from baselines.gendexgrasp.generator import SHIPPED, GenDexGraspGenerator
from ggn_bench.hands import load_hand
from tests.baselines.test_gendex_training import upstream_layout_state_dict
from tests.benchmarks.generation import bench_generation, shipped_or_random
from tests.synthetic import mesh_object


def _random_cvae(path):
    torch.save(upstream_layout_state_dict(seed=0), path)
    return path


@pytest.fixture(scope="module")
def checkpoint_path(tmp_path_factory):
    return shipped_or_random(SHIPPED, tmp_path_factory, _random_cvae)


@pytest.mark.parametrize("batch", [1, 10])
def test_bench_gendex_generate(benchmark, checkpoint_path, batch):
    gen = GenDexGraspGenerator(checkpoint=str(checkpoint_path))
    out = bench_generation(benchmark, gen, load_hand("allegro_wo_f2"), mesh_object("sphere", "sphere"), batch,
                           rounds=3 if batch == 1 else 1, group="gendexgrasp generate",
                           search_ms_per_grasp="search_s", cvae_ms_per_grasp="cvae_s")
    assert out.info["search"] == "fast" and out.info["batch"] == 10
