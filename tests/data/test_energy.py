"""The DexGraspNet energy and its annealed optimisation on one object."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from ggn_bench.contact.sdf import SDFQuery, compute_sdf
from ggn_bench.data.energy import TERMS, ContactSlots, HandGeometry, force_closure, grasp_energy
from ggn_bench.data.initialization import initial_states
from ggn_bench.data.optimizer import AnnealingParams, anneal
from ggn_bench.errors import GGNError
from ggn_bench.hands import load_hand


def test_force_closure_is_zero_for_opposed_contacts():
    p = torch.tensor([[[0.03, 0, 0], [-0.03, 0, 0], [0, 0.03, 0], [0, -0.03, 0]]], dtype=torch.float64)
    assert force_closure(p, p / 0.03).item() == pytest.approx(0.0, abs=1e-12)
    same_side = torch.tensor([[[1.0, 0, 0]] * 4], dtype=torch.float64)
    assert force_closure(p, same_side).item() > 1.0


def test_every_base_hand_has_contact_candidates():
    for name in ("barrett", "allegro", "shadow", "leap", "allegro_wo_f2"):
        geo = HandGeometry.build(load_hand(name))
        assert geo.num_candidates >= 20


def test_a_hand_without_candidates_is_a_clear_error():
    hand = load_hand("allegro")
    bare = type(hand).__new__(type(hand))
    bare.__dict__.update(hand.__dict__)
    bare.spec = hand.spec.replace(contact_candidates={})
    with pytest.raises(GGNError, match="no contact_candidates"):
        HandGeometry.build(bare)


def test_energy_terms_decrease_over_optimisation():
    torch.manual_seed(0)
    hand = load_hand("allegro")
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=32)
    sdf = SDFQuery(compute_sdf([cyl], resolution=40))
    geo = HandGeometry.build(hand)
    rng = np.random.default_rng(0)
    x0 = torch.as_tensor(initial_states(hand, cyl, 16, rng), dtype=torch.float32)
    gen = torch.Generator().manual_seed(0)
    slots = ContactSlots.build(geo, 4)
    c0 = slots.draw(16, gen)
    res = anneal(lambda p, c: grasp_energy(hand, geo, sdf, p, c), x0, c0, slots, geo.lower,
                 geo.upper, AnnealingParams(steps=60), gen)
    h = res.history  # columns: total, then TERMS
    dis, pen = 1 + TERMS.index("dis"), 1 + TERMS.index("pen")
    assert h[-1, 0] < 0.6 * h[0, 0], "total energy"
    assert h[-1, dis] < 0.6 * h[0, dis], "contact distance"
    assert h[-10:, pen].mean() < 0.01, "penetration stays small"
    q = res.pose[:, 9:]
    assert bool(((q >= geo.lower - 1e-6) & (q <= geo.upper + 1e-6)).all()), "joints projected into limits"


@pytest.mark.parametrize("name", ["barrett", "allegro", "shadow", "shadow_wo_f1"])
def test_per_finger_contacts_put_one_index_on_every_finger(name):
    geo = HandGeometry.build(load_hand(name))
    fingers = set(geo.cand_finger.tolist()) - {-1}
    slots = ContactSlots.build(geo, 4, "per_finger")
    assert slots.n == max(4, len(fingers))
    c = slots.draw(200, torch.Generator().manual_seed(0))
    for row in geo.cand_finger[c]:
        assert set(row.tolist()) == fingers


def test_any_contacts_draw_the_same_stream_as_before():
    """'any' must leave existing datasets reproducible: the same draws as torch.randint(C, (B, n))."""
    geo = HandGeometry.build(load_hand("allegro"))
    slots = ContactSlots.build(geo, 4, "any")
    a = slots.draw(16, torch.Generator().manual_seed(5))
    b = torch.randint(geo.num_candidates, (16, 4), generator=torch.Generator().manual_seed(5))
    assert torch.equal(a, b)


def test_unknown_contact_rule_is_a_clear_error():
    geo = HandGeometry.build(load_hand("allegro"))
    with pytest.raises(GGNError, match="unknown contact rule 'thumb'"):
        ContactSlots.build(geo, 4, "thumb")


def test_annealing_keeps_per_finger_contacts_on_their_fingers():
    hand = load_hand("barrett")
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=32)
    sdf = SDFQuery(compute_sdf([cyl], resolution=32))
    geo = HandGeometry.build(hand)
    slots = ContactSlots.build(geo, 4, "per_finger")
    gen = torch.Generator().manual_seed(0)
    x0 = torch.as_tensor(initial_states(hand, cyl, 8, np.random.default_rng(0)), dtype=torch.float32)
    res = anneal(lambda p, c: grasp_energy(hand, geo, sdf, p, c), x0, slots.draw(8, gen), slots, geo.lower,
                 geo.upper, AnnealingParams(steps=20), gen)
    for k, pool in enumerate(slots.pools):
        assert bool(torch.isin(res.contacts[:, k], pool).all()), f"index {k} left its finger"
