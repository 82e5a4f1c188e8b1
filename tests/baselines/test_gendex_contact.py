"""GenDexGrasp's contact map and particle search: a hand-computed map value, the chunked pair search
against the full (upstream-style) computation in values and gradients, the penetration rule, the
initialisation's palm placement, and the search lowering its energy."""

from __future__ import annotations

import math

import pytest
import torch
import trimesh

from baselines.gendexgrasp.config import GenDexConfig
from baselines.gendexgrasp.contact_map import (
    HandPoints,
    contact_values,
    pair_argmins,
    penetration_from_index,
)
from baselines.gendexgrasp.search import (
    energies,
    initial_particles,
    particle_search,
    robust_rot6d_to_matrix,
)
from ggn_bench.hands import load_hand


def test_contact_value_of_a_known_configuration() -> None:
    # object point at the origin, normal +z; hand point A 1 cm above it (aligned), B 8 mm to the side
    o = torch.tensor([[0.0, 0.0, 0.0]])
    n = torch.tensor([[0.0, 0.0, 1.0]])
    hand = torch.tensor([[[0.0, 0.0, 0.01], [0.008, 0.0, 0.0]]])
    # by hand: A: dist 0.01, cos 0.01 / (0.01 + 1e-5), aligned 0.01 exp(2 (1 - cos)); B: 0.008 e^2 = 0.059
    cos = 0.01 / (0.01 + 1e-5)
    d = math.sqrt(0.01 * math.exp(2 * (1 - cos)))
    expected = 1 - 2 * (1 / (1 + math.exp(-10 * d)) - 0.5)  # = 0.5375
    c = contact_values(hand, o, n, gamma=2.0)
    assert c.shape == (1, 1)
    assert float(c) == pytest.approx(expected, abs=1e-5)
    assert float(c) == pytest.approx(0.5375, abs=1e-3)
    # the aligned argmin picks A although B is nearer; the nearest object point of both is o
    idx, near = pair_argmins(hand, o, n, 2.0)
    assert idx.tolist() == [[0]] and near.tolist() == [[0, 0]]


def _full_contact(h: torch.Tensor, o: torch.Tensor, n: torch.Tensor, gamma: float) -> torch.Tensor:
    """Upstream's formulation: the whole (B, N, H) tensor at once."""
    diff = h[:, None, :, :] - o[None, :, None, :]
    dist = diff.norm(dim=-1)
    cos = (diff * n[None, :, None, :]).sum(-1) / (dist + 1e-5)
    d = torch.sqrt((dist * torch.exp(gamma * (1 - cos))).min(dim=2).values)
    return 1 - 2 * (torch.sigmoid(10 * d) - 0.5)


@pytest.mark.parametrize("chunk", [7, 300, 4000, 1 << 22])
def test_chunked_contact_map_equals_the_full_computation(chunk: int) -> None:
    g = torch.Generator().manual_seed(0)
    h = (torch.randn(3, 40, 3, generator=g, dtype=torch.float64) * 0.05).requires_grad_(True)
    o = torch.randn(50, 3, generator=g, dtype=torch.float64) * 0.03
    n = torch.nn.functional.normalize(torch.randn(50, 3, generator=g, dtype=torch.float64), dim=-1)
    w = torch.rand(3, 50, generator=g, dtype=torch.float64)
    ours = contact_values(h, o, n, 2.0, chunk=chunk)
    (grad_ours,) = torch.autograd.grad((ours * w).sum(), h)
    full = _full_contact(h, o, n, 2.0)
    (grad_full,) = torch.autograd.grad((full * w).sum(), h)
    torch.testing.assert_close(ours, full)
    torch.testing.assert_close(grad_ours, grad_full)
    near = pair_argmins(h, o, n, 2.0, chunk)[1]
    assert torch.equal(near, torch.cdist(h.detach(), o.expand(3, -1, -1)).argmin(dim=2))


def test_penetration_counts_only_points_behind_the_nearest_normal() -> None:
    o = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    n = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    hand = torch.tensor([[[0.0, 0.0, -0.002], [0.0, 0.0, 0.003]]])  # one inside (below), one outside
    _, near = pair_argmins(hand, o, n, 2.0)
    e = penetration_from_index(hand, near, o, n)
    assert float(e) == pytest.approx(0.002 / 2)


def test_robust_rot6d_keeps_a_rotation_and_rows_give_its_transpose() -> None:
    from scipy.spatial.transform import Rotation

    R = torch.as_tensor(Rotation.random(5, random_state=1).as_matrix())
    rows = R.reshape(5, 9)[:, :6]  # upstream stores the first two rows
    torch.testing.assert_close(robust_rot6d_to_matrix(rows), R.transpose(1, 2))


@pytest.fixture(scope="module")
def allegro_case():
    hand = load_hand("allegro")
    hp = HandPoints.sample(hand, seed=0, points_per_link=16)
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    from baselines.gendexgrasp.contact_map import sample_object

    pts, nrm = sample_object(mesh, 256, seed=0)
    return hand, hp, pts, nrm


def test_initial_palm_faces_the_object_from_one_radius(allegro_case) -> None:
    hand, hp, pts, _ = allegro_case
    cfg = GenDexConfig(particles=6)
    x = initial_particles(hp, 0.04, cfg, seed=3)
    from baselines.gendexgrasp.search import root_transform

    T = root_transform(x.double())
    palm = hand.palm_from_root_pose(T)
    # the palm frame's +z (the spec's palm normal) points at the object centre
    to_centre = torch.nn.functional.normalize(-palm[:, :3, 3], dim=-1)
    assert (palm[:, :3, 2] * to_centre).sum(-1).min() > 0.5
    lo, hi = torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)
    q = x[:, 9:].double()
    assert ((q >= lo - 1e-6) & (q <= lo + 0.5 * (hi - lo) + 1e-6)).all()


def test_particle_search_lowers_the_energy_and_is_deterministic(allegro_case) -> None:
    _, hp, pts, nrm = allegro_case
    cfg = GenDexConfig(particles=4, iterations=25)
    goal = torch.ones(len(pts))  # contact everywhere: the hand must approach
    a = particle_search(hp, pts, nrm, goal, cfg, seed=5)
    b = particle_search(hp, pts, nrm, goal, cfg, seed=5)
    assert a.last_mean_energy < a.first_mean_energy - 0.01
    assert torch.equal(a.q, b.q) and torch.equal(a.root_T, b.root_T)
    c = particle_search(hp, pts, nrm, goal, cfg, seed=6)
    assert not torch.equal(a.q, c.q)
    # the kept particle is the lowest reported energy among the particles before the last step
    assert a.energy >= 0 and a.q.shape == (hp.hand.dof,)


def test_joint_limits_enter_the_reported_energy_only(allegro_case) -> None:
    hand, hp, pts, nrm = allegro_case
    cfg = GenDexConfig(particles=2)
    x = initial_particles(hp, 0.04, cfg, seed=0)
    x[0, 9] = float(hand.upper[0]) + 0.3  # 0.3 rad beyond the limit
    x.requires_grad_(True)
    e = energies(x, hp, pts, nrm, torch.zeros(len(pts)), cfg)
    assert float((e.reported[0] - e.total[0]).detach()) == pytest.approx(0.3, abs=1e-5)
    assert float((e.reported[1] - e.total[1]).detach()) == pytest.approx(0.0, abs=1e-7)
    e.total.mean().backward()  # the optimised energy carries no limit term
    assert torch.isfinite(x.grad).all()


def test_two_level_argmin_is_torch_argmin_with_ties() -> None:
    from baselines.gendexgrasp.contact_map import GROUP, _argmin_last

    a = torch.randint(0, 5, (3, 7, 4 * GROUP), generator=torch.Generator().manual_seed(0)).float()
    assert torch.equal(_argmin_last(a), a.argmin(dim=-1))  # the first minimum, as torch's


def test_hand_points_follow_upstream_sampling_rules() -> None:
    barrett = load_hand("barrett")
    hp = HandPoints.sample(barrett, seed=0, points_per_link=128, barrett_palm_volume=1024)
    palm = hp.local[hp.palm_mask].numpy()
    assert 128 < len(palm) < 1024  # the volume samples that fall inside, out of 1024 (volume_mesh)
    assert barrett.collision_meshes[barrett.root_link].contains(palm).all()
    assert int((~hp.palm_mask).sum()) == 128 * (len(barrett.collision_meshes) - 1)
    shadow = HandPoints.sample(load_hand("shadow_wo_f2"), seed=0)  # a variant keeps its base hand's rule
    assert torch.bincount(shadow.link_index).max() == 64
    a = HandPoints.sample(load_hand("allegro"), seed=4)
    b = HandPoints.sample(load_hand("allegro"), seed=4)
    assert torch.equal(a.local, b.local) and not torch.equal(a.local, HandPoints.sample(a.hand, seed=5).local)
