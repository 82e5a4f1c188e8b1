"""DRO-Grasp's initial states (get_initial_q): the draws upstream makes, in the project's pose form."""

from __future__ import annotations

import math

import torch

from baselines.dro_grasp.initial import MAX_TILT, inference_start, initial_joints, training_start
from ggn_bench.geometry import axis_angle_to_matrix
from ggn_bench.hands.registry import load_hand


def _limits(name: str = "allegro") -> tuple[torch.Tensor, torch.Tensor]:
    hand = load_hand(name)
    return torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)


def test_joints_share_one_portion_towards_the_lower_limits():
    lo, hi = _limits()
    q = initial_joints(lo, hi, 500, torch.Generator().manual_seed(0))
    wide = hi - lo > 1e-6
    p = (hi - q)[:, wide] / (hi - lo)[wide]  # q = lo p + hi (1 - p)
    assert torch.allclose(p, p[:, :1].expand_as(p), atol=1e-9)  # one p per sample
    assert p.min() >= 0.65 - 1e-9 and p.max() <= 0.85 + 1e-9 and p.std() > 0.05


def test_training_start_tilts_the_target_about_an_axis_orthogonal_to_the_approach():
    lo, hi = _limits()
    gen = torch.Generator().manual_seed(1)
    target = torch.eye(4, dtype=torch.float64).repeat(200, 1, 1)
    target[:, :3, :3] = axis_angle_to_matrix(
        torch.nn.functional.normalize(torch.randn(200, 3, generator=gen, dtype=torch.float64), dim=-1),
        torch.rand(200, generator=gen, dtype=torch.float64) * 3)
    target[:, :3, 3] = torch.randn(200, 3, generator=gen, dtype=torch.float64) * 0.1
    q, root = training_start(target, lo, hi, torch.Generator().manual_seed(2))
    assert q.shape == (200, len(lo)) and torch.equal(root[:, :3, 3], target[:, :3, 3])
    rel = root[:, :3, :3] @ target[:, :3, :3].transpose(1, 2)  # the pre-multiplied tilt
    angle = torch.arccos(((rel.diagonal(dim1=1, dim2=2).sum(-1) - 1) / 2).clamp(-1, 1))
    assert angle.max() <= MAX_TILT + 1e-9 and angle.max() > 0.8 * MAX_TILT
    axis = torch.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]], -1)
    direction = -target[:, :3, 3] / target[:, :3, 3].norm(dim=-1, keepdim=True)
    cos = (torch.nn.functional.normalize(axis, dim=-1) * direction).sum(-1)
    assert cos.abs().max() < 1e-6


def test_inference_start_is_at_the_origin_and_reproducible():
    lo, hi = _limits("shadow")
    q1, r1 = inference_start(lo, hi, 64, torch.Generator().manual_seed(3))
    q2, r2 = inference_start(lo, hi, 64, torch.Generator().manual_seed(3))
    assert torch.equal(q1, q2) and torch.equal(r1, r2)
    assert torch.equal(r1[:, :3, 3], torch.zeros(64, 3, dtype=r1.dtype))
    R = r1[:, :3, :3]
    assert torch.allclose(R @ R.transpose(1, 2), torch.eye(3, dtype=R.dtype).expand(64, 3, 3), atol=1e-12)
    assert torch.allclose(torch.linalg.det(R), torch.ones(64, dtype=R.dtype))
    assert not torch.equal(inference_start(lo, hi, 64, torch.Generator().manual_seed(4))[1], r1)
    assert math.isclose(float(R[:, 2, 2].std()), 0.5, abs_tol=0.25)  # orientations spread
