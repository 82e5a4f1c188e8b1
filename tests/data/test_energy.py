"""The DexGraspNet energy and its annealed optimisation on one object."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from ggn_bench.data.energy import TERMS, HandGeometry, force_closure, grasp_energy
from ggn_bench.data.initialization import initial_states
from ggn_bench.data.optimizer import AnnealingParams, anneal
from ggn_bench.data.sdf import SDFQuery, compute_sdf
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
    c0 = torch.randint(geo.num_candidates, (16, 4), generator=gen)
    res = anneal(lambda p, c: grasp_energy(hand, geo, sdf, p, c), x0, c0, geo.num_candidates, geo.lower,
                 geo.upper, AnnealingParams(steps=60), gen)
    h = res.history  # columns: total, then TERMS
    dis, pen = 1 + TERMS.index("dis"), 1 + TERMS.index("pen")
    assert h[-1, 0] < 0.6 * h[0, 0], "total energy"
    assert h[-1, dis] < 0.6 * h[0, dis], "contact distance"
    assert h[-10:, pen].mean() < 0.01, "penetration stays small"
    q = res.pose[:, 9:]
    assert bool(((q >= geo.lower - 1e-6) & (q <= geo.upper + 1e-6)).all()), "joints projected into limits"
