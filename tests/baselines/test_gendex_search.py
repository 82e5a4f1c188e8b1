"""GenDexGrasp's CPU search (issue 36.1): the batched search is the one-at-a-time search to the
bit, a snapshot of a long search is a short search, the SDF penetration energy is zero outside
and the depth inside, the stale aligned argmin only ever lowers the contact value, the contact
kernel is exact at every padding, and every search field away from upstream is a recorded
deviation."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from baselines.gendexgrasp import search as search_mod
from baselines.gendexgrasp.config import SEARCHES, SearchConfig, exact_search, fast_search
from baselines.gendexgrasp.contact_map import (
    HandPoints,
    aligned_argmin,
    contact_from_index,
    sample_object,
    sdf_penetration,
)
from baselines.gendexgrasp.search import (
    Problems,
    batch_energies,
    initial_particles,
    particle_search,
    search_batch,
)
from ggn_bench.contact.penetration import part_planes, penetration_depth
from ggn_bench.contact.sdf import SDFQuery, compute_sdf
from ggn_bench.hands import load_hand


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box([0.08, 0.06, 0.05])
    return mesh, SDFQuery(compute_sdf([mesh], resolution=40))


def _problems(mesh, seeds, n=192):
    objs = [sample_object(mesh, n, s) for s in seeds]
    goals = [torch.rand(n, generator=torch.Generator().manual_seed(s)) for s in seeds]
    return [o[0] for o in objs], [o[1] for o in objs], goals


@pytest.mark.parametrize("hand_name", ["barrett", "allegro_wo_f2"])
@pytest.mark.parametrize("penetration", ["points", "sdf"])
def test_batched_search_is_the_one_at_a_time_search(box, hand_name, penetration) -> None:
    mesh, sdf = box
    hand = load_hand(hand_name)
    seeds = [11, 12, 13]
    # the Barrett palm's volume samples differ in number between seeds: the batch pads them
    hps = [HandPoints.sample(hand, s, 12, 12, 256) for s in seeds]
    cfg = SearchConfig(particles=3, iterations=7, penetration=penetration, contact_refresh=3)
    pts, nrm, goals = _problems(mesh, seeds)
    together = search_batch(hps, pts, nrm, goals, seeds, cfg, sdf=sdf).results
    for g, s in enumerate(seeds):
        alone = particle_search(hps[g], pts[g], nrm[g], goals[g], cfg, s, sdf=sdf)
        assert torch.equal(alone.q, together[g].q) and torch.equal(alone.root_T, together[g].root_T)
        assert alone.energy == together[g].energy and alone.index == together[g].index
    if hand_name == "barrett":
        assert len({hp.n_points for hp in hps}) > 1  # the padding was exercised


def test_stacked_hand_points_pad_with_weightless_repeats() -> None:
    hand = load_hand("barrett")
    hps = [HandPoints.sample(hand, s, 8, 8, 256) for s in (1, 2)]
    st = HandPoints.stack(hps)
    assert st.local.shape[:2] == (2, st.n_points) and st.weight is not None
    for g, hp in enumerate(hps):
        w = st.weight[g]
        assert int(w.sum()) == hp.n_points
        # the weighted points are the sample's own points, link by link
        torch.testing.assert_close(st.local[g][w > 0], hp.local)
        assert torch.equal(st.link_index[w > 0], hp.link_index)
    q = torch.zeros(4, hand.dof)
    T = torch.eye(4, dtype=torch.float64).expand(4, 4, 4)
    posed = st.posed(q.double(), T)
    for g, hp in enumerate(hps):
        torch.testing.assert_close(posed[2 * g][st.weight[g] > 0], hp.posed(q[:1].double(), T[:1])[0])


def test_a_snapshot_is_the_shorter_search_and_particle_subsets_nearly_so(box) -> None:
    mesh, _ = box
    hand = load_hand("allegro")
    hp = HandPoints.sample(hand, 0, 12)
    pts, nrm, goals = _problems(mesh, [3])
    long = search_batch([hp], pts, nrm, goals, [3], SearchConfig(particles=6, iterations=9), record=(0, 4, 9))
    short = search_batch([hp], pts, nrm, goals, [3], SearchConfig(particles=6, iterations=4)).results[0]
    assert torch.equal(long.select(4)[0].q, short.q) and long.select(4)[0].energy == short.energy
    assert torch.equal(long.select(9)[0].q, long.results[0].q)
    none = search_batch([hp], pts, nrm, goals, [3], SearchConfig(particles=6, iterations=0)).results[0]
    assert torch.equal(long.select(0)[0].q, none.q)
    # the first p of P particles are a p-particle search's: the same draws; the mean over
    # particles scales the gradient, which Adam undoes up to its eps
    few = search_batch([hp], pts, nrm, goals, [3], SearchConfig(particles=2, iterations=9)).results[0]
    sub = long.select(9, particles=2)[0]
    assert sub.index == few.index
    torch.testing.assert_close(sub.q, few.q, atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="record"):
        search_batch([hp], pts, nrm, goals, [3], SearchConfig(particles=2, iterations=3), record=(5,))


def test_sdf_penetration_is_zero_outside_and_the_depth_inside(box) -> None:
    mesh, sdf = box
    g = torch.Generator().manual_seed(0)
    far = torch.randn(2, 50, 3, generator=g) * 0.01 + torch.tensor([0.15, 0.0, 0.0])
    assert torch.equal(sdf_penetration(far, sdf), torch.zeros(2))
    # outside but close to the faces: still no penetration
    near = torch.tensor([[[0.045, 0.0, 0.0], [0.0, 0.035, 0.0], [0.0, 0.0, 0.03], [0.05, 0.04, 0.03]]])
    assert float(sdf_penetration(near, sdf)) == 0.0
    # inside: the mean depth, against the exact depth below the convex part (trilinear grid)
    inside = (torch.rand(1, 200, 3, generator=g) - 0.5) * torch.tensor([0.07, 0.05, 0.04])
    exact = penetration_depth(inside[0].double().numpy(), part_planes([mesh]))
    assert float(sdf_penetration(inside, sdf)) > 0.005
    assert float(sdf_penetration(inside, sdf)) == pytest.approx(float(exact.mean()), abs=1.5e-3)
    # the gradient of the energy pushes a point 1 cm below the +x face out through it
    p = torch.tensor([[[0.03, 0.0, 0.0]]], requires_grad=True)
    e = sdf_penetration(p, sdf)
    assert float(e.detach()) == pytest.approx(0.01, abs=1.5e-3)
    (grad,) = torch.autograd.grad(e, p)
    assert float(grad[0, 0, 0]) < -0.9 and float(grad[0, 0, 1:].abs().max()) < 0.1
    # weights: a weight-0 point inside counts for nothing
    both = torch.cat([far[:1, :1], p.detach()], dim=1)
    assert float(sdf_penetration(both, sdf, torch.tensor([[1.0, 0.0]]))) == 0.0


def test_a_stale_argmin_only_lowers_the_contact_value(box) -> None:
    """contact_refresh > 1 keeps the last argmin: its aligned distance is >= the minimum, so each
    object point's c is <= the exact one; at a refresh it is the exact one."""
    mesh, _ = box
    hand = load_hand("allegro")
    hp = HandPoints.sample(hand, 0, 16)
    pts, nrm, goals = _problems(mesh, [4])
    cfg = SearchConfig(particles=4, iterations=1)
    x0 = initial_particles(hp, float(pts[0].norm(dim=1).max()), cfg, 4)
    x1 = x0.clone()
    x1[:, :3] += 0.01 * torch.randn(4, 3, generator=torch.Generator().manual_seed(1))
    x1[:, 9:] += 0.05
    prob = Problems(pts, nrm, goals, 4)
    st = HandPoints.stack([hp])
    _, idx0 = batch_energies(x0, st, prob, cfg)
    e_fresh, idx1 = batch_energies(x1, st, prob, cfg)
    e_stale, kept = batch_energies(x1, st, prob, cfg, idx=idx0)
    assert kept is idx0 and not torch.equal(idx0, idx1)
    h = st.posed(x1[:, 9:], search_mod.root_transform(x1))
    c_fresh = contact_from_index(h, idx1, prob.pts_b, prob.normals_b, 2.0)
    c_stale = contact_from_index(h, idx0, prob.pts_b, prob.normals_b, 2.0)
    assert (c_stale <= c_fresh + 1e-6).all() and (c_stale < c_fresh - 1e-4).any()
    assert torch.equal(e_stale.penetration, e_fresh.penetration)


def test_contact_refresh_searches_the_argmin_every_kth_iteration(box, monkeypatch) -> None:
    mesh, _ = box
    hp = HandPoints.sample(load_hand("shadow"), 0, 8, 8)
    pts, nrm, goals = _problems(mesh, [1, 2])
    calls = []
    real = search_mod.aligned_argmin
    monkeypatch.setattr(search_mod, "aligned_argmin", lambda *a, **k: calls.append(1) or real(*a, **k))
    res = search_batch([hp, hp], pts, nrm, goals, [1, 2], SearchConfig(particles=2, iterations=7, contact_refresh=3))
    assert len(calls) == 2 * 3  # iterations 0, 3 and 6, once per grasp
    assert all(r.last_mean_energy < r.first_mean_energy for r in res.results)


@pytest.mark.parametrize("H", [64, 100, 2048])
def test_aligned_argmin_is_exact_at_every_padding(H) -> None:
    """Row lengths are padded to an odd multiple of 64 (2048 -> 2112, 64 -> 64, 100 -> 192): the
    padding is never chosen and the index is the brute-force argmin (up to float ties)."""
    g = torch.Generator().manual_seed(H)
    h = torch.randn(5, H, 3, generator=g) * 0.05
    o = torch.randn(70, 3, generator=g) * 0.03
    n = torch.nn.functional.normalize(torch.randn(70, 3, generator=g), dim=-1)
    idx = aligned_argmin(h, o, n, 2.0, chunk=4096)
    assert int(idx.max()) < H
    diff = h[:, None].double() - o[None, :, None].double()
    dist = diff.norm(dim=-1)
    a = dist * torch.exp(2.0 * (1 - (diff * n[None, :, None].double()).sum(-1) / (dist + 1e-5)))
    best = a.min(dim=2).values
    chosen = torch.gather(a, 2, idx.unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(chosen, best, rtol=2e-6, atol=0)


def test_every_search_field_away_from_upstream_is_a_deviation() -> None:
    assert exact_search().deviations() == () and SearchConfig(batch=3).deviations() == ()
    fast = fast_search()
    devs = fast.deviations()
    changed = [f for f in ("particles", "iterations", "object_points", "penetration", "contact_refresh",
                           "points_per_link") if getattr(fast, f) != getattr(exact_search(), f)]
    assert len(devs) == len(changed) >= 3
    assert any("signed distance" in d for d in devs) == (fast.penetration == "sdf")
    assert set(SEARCHES) == {"fast", "exact"}
    with pytest.raises(ValueError, match="penetration"):
        SearchConfig(penetration="mesh")
    with pytest.raises(ValueError, match="contact_refresh"):
        SearchConfig(contact_refresh=0)


def test_the_fast_search_lowers_the_energy_on_a_real_hand(box) -> None:
    mesh, sdf = box
    hand = load_hand("allegro_wo_f2")
    cfg = fast_search().replace(particles=4, iterations=12)
    hp = HandPoints.sample(hand, 2, 32)
    pts, nrm, goals = _problems(mesh, [2], n=cfg.object_points)
    goal = torch.ones_like(goals[0])  # contact everywhere: the hand must approach
    r = particle_search(hp, pts[0], nrm[0], goal, cfg, 2, sdf=sdf)
    assert r.last_mean_energy < r.first_mean_energy - 0.01
    assert np.isfinite(r.energy) and r.q.shape == (hand.dof,)
