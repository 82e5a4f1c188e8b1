"""Benchmarks: batched FK + surface points per hand (run: nox -s bench, or
``pytest tests/benchmarks --benchmark-enable``). In the normal test run each body runs once."""

from __future__ import annotations

import pytest
import torch

from ggn_bench.hands import load_hand


@pytest.mark.parametrize("batch", [1, 1024])
@pytest.mark.parametrize("name", ["barrett", "allegro", "shadow"])
def test_bench_fk_surface_points(benchmark, name, batch):
    torch.set_num_threads(1)
    hand = load_hand(name)
    q = torch.as_tensor(hand.random_q(batch, seed=0), dtype=torch.float32)
    pose = torch.tensor([0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0]).expand(batch, 7)
    benchmark.group = f"fk+points batch {batch}"
    benchmark.extra_info.update(hand=name, batch=batch, nodes=hand.graph.num_nodes, dof=hand.dof)
    pts = benchmark(lambda: hand.surface_points(q, pose))
    assert pts.shape == (batch, hand.graph.num_nodes, 64, 3)


@pytest.mark.parametrize("name", ["allegro"])
def test_bench_fk_backward(benchmark, name):
    torch.set_num_threads(1)
    hand = load_hand(name)
    q = torch.as_tensor(hand.random_q(1024, seed=0), dtype=torch.float32).requires_grad_(True)
    benchmark.group = "fk+points backward batch 1024"

    def step():
        q.grad = None
        hand.surface_points(q).square().sum().backward()
        return q.grad

    g = benchmark(step)
    assert torch.isfinite(g).all()
