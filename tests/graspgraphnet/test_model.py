"""The network: FK over the hand graph, shapes for every hand, parameter count, ablations."""

from __future__ import annotations

import pytest
import torch

from ggn_bench.geometry import pose_to_matrix
from ggn_bench.graspgraphnet.config import ModelConfig
from ggn_bench.graspgraphnet.flow import (
    FlowPairs,
    integrate,
    rollout_states,
    start_palms,
    training_states,
)
from ggn_bench.graspgraphnet.handgraph import HandGraph
from ggn_bench.graspgraphnet.hierarchy import HierarchyCache, object_batch
from ggn_bench.graspgraphnet.model import (
    PALM_DIM,
    GraspGraphNet,
    grasp_from_state,
    state_from_grasp,
)
from ggn_bench.hands import hand_names, load_hand

ALL_HANDS = hand_names("all")


@pytest.fixture(scope="module")
def model() -> GraspGraphNet:
    torch.manual_seed(0)
    return GraspGraphNet().eval()


def _inputs(model, hand, obj, n: int = 3, seed: int = 0):
    hg = HandGraph.from_hand(hand, model.cfg.translation_scale)
    ob = object_batch([obj], HierarchyCache(model.cfg.levels, model.cfg.knn_within, model.cfg.knn_group, disk=False),
                      model.cfg.translation_scale)
    gen = torch.Generator().manual_seed(seed)
    T0 = start_palms(torch.as_tensor(obj.points, dtype=torch.float64), n, gen, (0.02, 0.06))
    x0 = state_from_grasp(hg, T0, hg.open_q.double().expand(n, -1), model.cfg.translation_scale).float()
    return hg, model.hand_context(hg), model.encode_objects(ob), torch.zeros(n, dtype=torch.long), x0


@pytest.mark.parametrize("name", ALL_HANDS)
def test_graph_fk_matches_hand_model(name):
    hand = load_hand(name)
    hg = HandGraph.from_hand(hand, 10.0, dtype=torch.float64)
    q = torch.as_tensor(hand.random_q(16, seed=3))
    root = pose_to_matrix(torch.nn.functional.pad(torch.randn(16, 7, dtype=torch.float64), (0, 0)))
    ref = hand.node_frames(q, root)
    R, t = hg.forward_kinematics(q, root)
    assert torch.allclose(R, ref[..., :3, :3], atol=1e-10)
    assert torch.allclose(t, ref[..., :3, 3], atol=1e-10)
    # a different q must move some node (the comparison is not vacuous)
    _, t2 = hg.forward_kinematics(torch.as_tensor(hand.random_q(16, seed=4)), root)
    assert (t2 - t).abs().max() > 1e-3


def test_graph_fk_is_differentiable(hands):
    hand = hands["allegro"]
    hg = HandGraph.from_hand(hand, 10.0)
    q = torch.as_tensor(hand.random_q(2, seed=0), dtype=torch.float32).requires_grad_()
    _, t = hg.forward_kinematics(q, torch.eye(4).expand(2, 4, 4))
    t.sum().backward()
    assert torch.isfinite(q.grad).all() and q.grad.abs().sum() > 0


def test_parameter_count(model):
    n = model.num_parameters()
    print(f"GraspGraphNet parameters: {n}")
    assert 1.3e6 <= n <= 1.7e6


@pytest.mark.parametrize("name", ALL_HANDS)
def test_output_shape_follows_the_hand(model, objects, name):
    hand = load_hand(name)
    hg, hctx, octx, so, x0 = _inputs(model, hand, objects["sphere"])
    assert x0.shape == (3, PALM_DIM + hand.dof)
    with torch.no_grad():
        v = model(hg, hctx, octx, so, x0, torch.full((3,), 0.5))
    assert v.shape == (3, PALM_DIM + hand.dof) and torch.isfinite(v).all()


def test_state_round_trip(hands):
    hand = hands["allegro"]
    hg = HandGraph.from_hand(hand, 10.0, dtype=torch.float64)
    T = start_palms(torch.randn(50, 3, dtype=torch.float64) * 0.03, 5, torch.Generator().manual_seed(0), (0.02, 0.06))
    q = torch.as_tensor(hand.random_q(5, seed=1))
    T2, q2 = grasp_from_state(hg, state_from_grasp(hg, T, q, 10.0), 10.0)
    assert torch.allclose(T, T2, atol=1e-9) and torch.allclose(q, q2, atol=1e-9)


@pytest.mark.parametrize("switch", [dict(cross_attention=False), dict(world_edges=False), dict(direct_regression=True)])
def test_architecture_ablations_run(objects, hands, switch):
    torch.manual_seed(0)
    m = GraspGraphNet(ModelConfig(**switch)).eval()
    hg, hctx, octx, so, x0 = _inputs(m, hands["allegro"], objects["box"])
    x = integrate(m, hg, hctx, octx, so, x0, steps=3)
    assert x.shape == x0.shape and torch.isfinite(x).all()
    if switch.get("cross_attention") is False:
        assert m.cross_attention is None
    if switch.get("world_edges") is False:
        assert m.world_layers is None


def test_direct_regression_is_one_pass(objects, hands):
    torch.manual_seed(0)
    m = GraspGraphNet(ModelConfig(direct_regression=True)).eval()
    hg, hctx, octx, so, x0 = _inputs(m, hands["barrett"], objects["box"])
    assert torch.equal(integrate(m, hg, hctx, octx, so, x0, steps=1), integrate(m, hg, hctx, octx, so, x0, steps=10))


@pytest.mark.parametrize("steps", [1, 2, 3, 5, 10, 20])
def test_steps_and_static_edges(model, objects, hands, steps):
    hg, hctx, octx, so, x0 = _inputs(model, hands["allegro"], objects["sphere"])
    dyn = integrate(model, hg, hctx, octx, so, x0, steps=steps)
    static = integrate(model, hg, hctx, octx, so, x0, steps=steps, static_world_edges=True)
    assert torch.isfinite(dyn).all() and torch.isfinite(static).all()
    if steps == 1:  # with one step both use the edges of x0
        assert torch.allclose(dyn, static)


def test_static_edges_are_those_of_x0(model, objects, hands):
    hg, hctx, octx, so, x0 = _inputs(model, hands["allegro"], objects["sphere"])
    edges = model.world_edges(hg, hctx, octx, so, x0)
    assert edges.shape == (x0.shape[0], hg.num_nodes, model.cfg.world_k)
    v_given = model(hg, hctx, octx, so, x0, torch.zeros(3), edges)
    v_rebuilt = model(hg, hctx, octx, so, x0, torch.zeros(3))
    assert torch.allclose(v_given, v_rebuilt)


def test_hierarchy_cache_is_deterministic(objects, tmp_path, monkeypatch):
    monkeypatch.setenv("GGN_BENCH_CACHE", str(tmp_path))
    cfg = ModelConfig()
    a = HierarchyCache(cfg.levels, cfg.knn_within, cfg.knn_group).get(objects["box"])
    b = HierarchyCache(cfg.levels, cfg.knn_within, cfg.knn_group).get(objects["box"])  # from disk
    assert list(tmp_path.rglob("*.npz"))
    assert [s.shape[0] for s in a.sample] == list(cfg.levels)
    for x, y in zip(a.knn + a.group + a.sample, b.knn + b.group + b.sample):
        assert (x == y).all()


def test_rollout_states_are_the_samplers_partial_paths(model, objects, hands):
    hg, hctx, octx, so, x0 = _inputs(model, hands["allegro"], objects["sphere"], n=4)
    full = integrate(model, hg, hctx, octx, so, x0, steps=3)
    taken = torch.tensor([0, 3, 1, 3])
    xs = rollout_states(model, hg, hctx, octx, so, x0, taken, steps=3)
    assert torch.equal(xs[0], x0[0]) and torch.allclose(xs[[1, 3]], full[[1, 3]], atol=1e-6)
    one = x0[2:3] + model(hg, hctx, octx, so[2:3], x0[2:3], torch.zeros(1)).float() / 3
    assert torch.allclose(xs[2:3], one, atol=1e-6)


def test_rollout_training_states_aim_at_x1_from_the_samplers_state(model, objects, hands):
    hg, hctx, octx, so, x0 = _inputs(model, hands["allegro"], objects["sphere"], n=64)
    x1 = x0 + torch.randn(x0.shape, generator=torch.Generator().manual_seed(1)) * 0.3
    pairs = FlowPairs(x0, x1, so)
    # the published objective: on the straight line, target x1 - x0, and rollouts off draw nothing extra
    t, xt, target = training_states(model, hg, hctx, octx, pairs, torch.Generator().manual_seed(0))
    t_off, _, _ = training_states(model, hg, hctx, octx, pairs, torch.Generator().manual_seed(0), rollout_fraction=0.0)
    assert torch.equal(t, t_off) and torch.allclose(xt, (1 - t[:, None]) * x0 + t[:, None] * x1)
    assert torch.allclose(target, x1 - x0)
    # all rollouts: grid times 1/3 and 2/3, states on the sampler's path, targets that land on x1
    t, xt, target = training_states(model, hg, hctx, octx, pairs, torch.Generator().manual_seed(0),
                                    rollout_fraction=1.0, rollout_steps=3)
    k = torch.round(t * 3).long()
    assert set(k.tolist()) == {1, 2} and torch.allclose(t, k / 3)
    assert torch.allclose(xt, rollout_states(model, hg, hctx, octx, so, x0, k, 3), atol=1e-6)
    assert torch.allclose(xt + (1 - t[:, None]) * target, x1, atol=1e-5)
    # an untrained model is off the line
    assert not torch.allclose(xt, (1 - t[:, None]) * x0 + t[:, None] * x1, atol=1e-3)
    # half: some of each
    t, _, _ = training_states(model, hg, hctx, octx, pairs, torch.Generator().manual_seed(0), rollout_fraction=0.5)
    on_grid = torch.isclose(t * 3, torch.round(t * 3), atol=1e-6) & (t > 0.1)
    assert 10 < int(on_grid.sum()) < 54
