"""DRO-Grasp's initial hand states: the pose the robot cloud is given in before the network
predicts where it ends up (``utils/hand_model.py:122-156``, ``get_initial_q``).

Upstream writes a state as 6 virtual root joints (x, y, z, then intrinsic X, Y, Z rotations)
plus the hand's joints; here a state is a root-link pose ``root_T`` (4x4, object frame) plus the
actuated ``q``, the project's convention. The draws are the same:

- joints (both modes): every joint at ``lower * p + upper * (1 - p)`` with one
  ``p ~ U(0.65, 0.85)`` per sample, shared by all its joints (``:128-131``, ``:148-151``);
- training (from a target grasp): the target's translation; its rotation pre-multiplied by a
  rotation of ``U(0, max_angle)`` (pi/6) about a random axis orthogonal to the direction from
  the root towards the object origin (``:138-146``);
- inference: translation 0; Euler angles X, Y ~ U(-pi, pi), Z ~ U(-pi/2, pi/2) composed as the
  virtual joints compose them, R = Rx Ry Rz (``:124-126``; not uniform on SO(3), kept as is).

Deviation: draws come from a ``torch.Generator`` (reproducible per seed), not Python's
``random`` and torch's global generator.
"""

from __future__ import annotations

import math

import torch

from ggn_bench.api import axis_angle_to_matrix

MAX_TILT = math.pi / 6  # get_initial_q(max_angle=pi/6)
OPEN_PORTION = (0.65, 0.85)


def initial_joints(lower: torch.Tensor, upper: torch.Tensor, n: int, gen: torch.Generator) -> torch.Tensor:
    """(n, J): each sample's joints at one shared portion p ~ U(0.65, 0.85) towards the lower limits."""
    lo, hi = OPEN_PORTION
    p = lo + (hi - lo) * torch.rand(n, 1, generator=gen, dtype=lower.dtype)
    return lower * p + upper * (1 - p)


def _rot(axis: int, angle: torch.Tensor) -> torch.Tensor:
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(angle), torch.zeros_like(angle)
    rows = {
        0: [[one, zero, zero], [zero, c, -s], [zero, s, c]],
        1: [[c, zero, s], [zero, one, zero], [-s, zero, c]],
        2: [[c, -s, zero], [s, c, zero], [zero, zero, one]],
    }[axis]
    return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)


def inference_start(lower: torch.Tensor, upper: torch.Tensor, n: int, gen: torch.Generator
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """(q (n, J), root_T (n, 4, 4)) for sampling: a random orientation at the origin, open joints."""
    dtype = lower.dtype
    angles = (torch.rand(n, 3, generator=gen, dtype=dtype) * 2 - 1) * math.pi
    angles[:, 2] /= 2
    root = torch.eye(4, dtype=dtype).repeat(n, 1, 1)
    root[:, :3, :3] = _rot(0, angles[:, 0]) @ _rot(1, angles[:, 1]) @ _rot(2, angles[:, 2])
    return initial_joints(lower, upper, n, gen), root


def training_start(target_root: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor, gen: torch.Generator,
                   max_angle: float = MAX_TILT) -> tuple[torch.Tensor, torch.Tensor]:
    """(q (n, J), root_T (n, 4, 4)) near a target grasp's root pose ``target_root`` (n, 4, 4)."""
    n, dtype = len(target_root), target_root.dtype
    t = target_root[:, :3, 3]
    direction = -t / t.norm(dim=-1, keepdim=True)
    angle = torch.rand(n, generator=gen, dtype=dtype) * max_angle
    axis = torch.randn(n, 3, generator=gen, dtype=dtype)
    axis = axis - (axis * direction).sum(-1, keepdim=True) * direction  # orthogonal to the approach
    axis = axis / axis.norm(dim=-1, keepdim=True)
    root = target_root.clone()
    root[:, :3, :3] = axis_angle_to_matrix(axis, angle) @ target_root[:, :3, :3]
    return initial_joints(lower, upper, n, gen), root
