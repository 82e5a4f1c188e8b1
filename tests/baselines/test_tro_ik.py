"""The shared pieces TRO-Grasp adds to ``baselines.common``: the Levenberg-Marquardt position IK
(reachable targets are reached, upstream's accept/reject damping, the soft limit cost) and the
basis point set (bps_torch's seeded basis, nearest distances)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from baselines.common import LMConfig, LMPositionIK, bps_basis, bps_dists
from ggn_bench.geometry import axis_angle_to_matrix
from ggn_bench.hands import load_hand


@pytest.fixture(scope="module")
def allegro():
    return load_hand("allegro")


def _reachable(hand, n: int, seed: int):
    gen = torch.Generator().manual_seed(seed)
    lo, hi = torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)
    q = lo + (hi - lo) * (0.2 + 0.6 * torch.rand(n, hand.dof, generator=gen, dtype=torch.float64))
    axis = torch.randn(n, 3, generator=gen, dtype=torch.float64)
    root = torch.eye(4, dtype=torch.float64).repeat(n, 1, 1)
    root[:, :3, :3] = axis_angle_to_matrix(axis / axis.norm(dim=-1, keepdim=True),
                                           torch.rand(n, generator=gen, dtype=torch.float64) * 3)
    root[:, :3, 3] = 0.05 * torch.randn(n, 3, generator=gen, dtype=torch.float64)
    return q, root, gen


def test_lm_ik_reaches_reachable_link_origins_from_a_nearby_seed(allegro):
    links = list(range(len(allegro.link_names)))
    ik = LMPositionIK(allegro, links)
    q, root, gen = _reachable(allegro, 6, seed=0)
    targets = allegro.forward_kinematics(q, root)[:, links, :3, 3]
    q0 = torch.minimum(torch.maximum(q + 0.15 * torch.randn(q.shape, generator=gen, dtype=torch.float64),
                                     torch.as_tensor(allegro.lower)), torch.as_tensor(allegro.upper))
    tilt = torch.eye(4, dtype=torch.float64).repeat(6, 1, 1)
    tilt[:, :3, :3] = axis_angle_to_matrix(torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64).expand(6, 3),
                                           torch.full((6,), 0.3, dtype=torch.float64))
    root0 = tilt @ root
    root0[:, :3, 3] += 0.02
    start = (allegro.forward_kinematics(q0, root0)[:, links, :3, 3] - targets).norm(dim=-1).mean(-1)
    res = ik.solve(targets, q0, root0)
    assert res.iterations == 64  # exactly upstream's count, no early stop
    assert (start > 0.01).all()
    assert (res.max_error < 1e-3).all(), res.max_error
    assert torch.allclose(torch.linalg.det(res.root_T[:, :3, :3]), torch.ones(6, dtype=torch.float64))


def test_lm_ik_rejects_steps_that_do_not_reduce_the_cost(allegro):
    ik = LMPositionIK(allegro, [0, 5])
    q, root, _ = _reachable(allegro, 3, seed=1)
    targets = allegro.forward_kinematics(q, root)[:, [0, 5], :3, 3] + 0.3  # partly unreachable
    cfg = LMConfig(iterations=1)
    before = (allegro.forward_kinematics(q, root)[:, [0, 5], :3, 3] - targets).norm(dim=-1).mean(-1)
    res = ik.solve(targets, q, root, cfg)
    assert (res.residual <= before + 1e-12).all()


def test_lm_ik_limit_cost_pulls_joints_back_inside(allegro):
    """With a target the joints reach only past their limits, the weight-10 soft limit cost keeps
    the overshoot small (upstream's pk.costs.limit_cost); a zero weight lets it grow."""
    links = list(range(len(allegro.link_names)))
    q, root, _ = _reachable(allegro, 2, seed=2)
    hi = torch.as_tensor(allegro.upper)
    q_far = q.clone()
    q_far[:, 1] = hi[1] + 0.6
    targets = allegro.forward_kinematics(q_far, root)[:, links, :3, 3]
    ik = LMPositionIK(allegro, links)
    soft = ik.solve(targets, q, root).q[:, 1] - hi[1]
    free = ik.solve(targets, q, root, LMConfig(limit_weight=0.0)).q[:, 1] - hi[1]
    assert (free > 0.4).all()
    assert (soft < free - 0.2).all()


def test_bps_basis_is_bps_torchs_seeded_uniform_ball():
    basis = bps_basis(124, 3, 1.0, seed=13)
    state = np.random.get_state()
    try:
        np.random.seed(13)  # bps_torch tools.sample_sphere_uniform
        x = np.random.normal(size=[124, 3])
        x = x / np.sqrt(np.sum(np.square(x), axis=1)).reshape([-1, 1])
        ref = x * np.power(np.random.uniform(size=[124, 1]), 1.0 / 3)
    finally:
        np.random.set_state(state)
    assert np.allclose(basis.numpy(), ref)
    assert basis.norm(dim=-1).max() <= 1.0


def test_bps_dists_are_nearest_point_distances():
    basis = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], dtype=torch.float64)
    pts = torch.tensor([[0.0, 0.5, 0.0], [2.0, 0.0, 0.0], [0.9, 0.0, 0.0]], dtype=torch.float64)
    assert torch.allclose(bps_dists(pts, basis), torch.tensor([0.5, 0.1], dtype=torch.float64))
    assert bps_dists(pts.unsqueeze(0).repeat(3, 1, 1), basis).shape == (3, 2)
