"""Batched Levenberg-Marquardt position IK, as TRO-Grasp fits joints to predicted link origins.

Upstream (``TRO:utils/pyroki_ik.py:95-173``, called from ``test.py:88-100``) solves, per sample,
with pyroki/jaxls: residuals ``10 * (FK(q) - target)`` for every target link (the ``links_pc``
links) plus pyroki's ``limit_cost`` with weight 10 (``10 * max(0, q - upper)`` and
``10 * max(0, lower - q)``); a dense Cholesky solve of ``(J^T J + lambda I) d = -J^T r``;
``lambda`` starts at 10 (``TrustRegionConfig(lambda_initial=10)``); a step is accepted when its
gain ratio ``(cost_new - cost) / (|J d + r|^2 - cost)`` is at least 1e-3, then ``lambda`` is
halved, else doubled (clamped to [1e-5, 1e10]; jaxls defaults); exactly 64 iterations
(``early_termination=False``).  The seed is the random initial state (as DRO-Grasp's test).

Deviations: the root is a free rigid pose (translation plus a left-multiplied rotation step
Exp(w), world axes, as :class:`baselines.common.ik.PositionIK`), not six Euler virtual joints, so
the limit cost covers the hand's joints only (upstream also bounds the virtual joints, whose
limits are wide); the Jacobian is :meth:`PositionIK.jacobian` (analytic, mimic joints folded
into their leaders).  Torch, batched over samples, float64 recommended.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from baselines.common.ik import IKResult, PositionIK, check_inputs
from ggn_bench.api import HandModel


@dataclass(frozen=True)
class LMConfig:
    """Upstream's settings (pyroki_ik.py:150-173 and the jaxls defaults)."""

    iterations: int = 64
    position_weight: float = 10.0
    limit_weight: float = 10.0
    lambda_initial: float = 10.0
    lambda_factor: float = 2.0
    lambda_min: float = 1e-5
    lambda_max: float = 1e10
    step_quality_min: float = 1e-3


class LMPositionIK:
    """LM IK for one hand and a fixed list of target links; build once, :meth:`solve` many times."""

    def __init__(self, hand: HandModel, target_links: Sequence[int | str]) -> None:
        self.hand = hand
        self._pik = PositionIK(hand, target_links)
        self.frames = self._pik.frames

    def _residual(self, q: torch.Tensor, root: torch.Tensor, targets: torch.Tensor, lo: torch.Tensor,
                  hi: torch.Tensor, cfg: LMConfig, with_jacobian: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Stacked residuals (B, 3K + 2J) and, optionally, their Jacobian (B, 3K + 2J, 6 + J)."""
        B, J = q.shape
        if with_jacobian:
            p, Jp = self._pik.jacobian(q, root)
        else:
            p, Jp = self._pik.positions(q, root), None
        r_pos = cfg.position_weight * (p - targets).reshape(B, -1)
        over, under = q - hi, lo - q
        r_lim = cfg.limit_weight * torch.cat([over.clamp_min(0), under.clamp_min(0)], -1)
        r = torch.cat([r_pos, r_lim], -1)
        if not with_jacobian:
            return r, None
        n = 6 + J
        J_pos = cfg.position_weight * Jp.reshape(B, -1, n)
        eye = torch.eye(J, dtype=q.dtype, device=q.device)
        J_over = torch.zeros(B, J, n, dtype=q.dtype, device=q.device)
        J_under = torch.zeros_like(J_over)
        J_over[:, :, 6:] = cfg.limit_weight * eye * (over > 0).to(q.dtype).unsqueeze(-1)
        J_under[:, :, 6:] = -cfg.limit_weight * eye * (under > 0).to(q.dtype).unsqueeze(-1)
        return r, torch.cat([J_pos, J_over, J_under], 1)

    def solve(self, targets: torch.Tensor, q0: torch.Tensor, root0: torch.Tensor,
              config: LMConfig = LMConfig()) -> IKResult:
        """Fit ``q`` (B, J) and root poses (B, 4, 4) from ``q0`` and ``root0`` so that the target
        links' origins reach ``targets`` (B, K, 3).  ``q`` is not clamped (upstream's limits are a
        soft cost); ``IKResult.residual`` / ``max_error`` are unweighted distances (m)."""
        B = targets.shape[0]
        lo, hi = check_inputs(self.hand, len(self.frames), targets, q0, root0)
        dt, dev = targets.dtype, targets.device
        q, root = q0.to(dt).clone(), root0.to(dt).clone()
        lam = torch.full((B,), config.lambda_initial, dtype=dt, device=dev)
        r, _ = self._residual(q, root, targets, lo, hi, config, with_jacobian=False)
        cost = (r * r).sum(-1)
        for _ in range(config.iterations):
            r, Jr = self._residual(q, root, targets, lo, hi, config, with_jacobian=True)
            A = Jr.mT @ Jr
            A = A + lam[:, None, None] * torch.eye(A.shape[-1], dtype=dt, device=dev)
            g = (Jr.mT @ r.unsqueeze(-1)).squeeze(-1)
            step = -torch.linalg.solve(A, g)
            q_new, root_new = _apply(q, root, step)
            r_new, _ = self._residual(q_new, root_new, targets, lo, hi, config, with_jacobian=False)
            cost_new = (r_new * r_new).sum(-1)
            predicted = ((Jr @ step.unsqueeze(-1)).squeeze(-1) + r).square().sum(-1)
            quality = (cost_new - cost) / (predicted - cost)
            accept = quality >= config.step_quality_min
            q = torch.where(accept[:, None], q_new, q)
            root = torch.where(accept[:, None, None], root_new, root)
            cost = torch.where(accept, cost_new, cost)
            lam = torch.where(accept, lam / config.lambda_factor,
                              (lam * config.lambda_factor).clamp(config.lambda_min, config.lambda_max))
        err = (self._pik.positions(q, root) - targets).norm(dim=-1)
        return IKResult(q=q, root_T=root, residual=err.mean(-1), max_error=err.amax(-1), iterations=config.iterations)


def _apply(q: torch.Tensor, root: torch.Tensor, step: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """q + step; the root translated by step[:3] and rotated by Exp(step[3:6]) on the left."""
    w = step[:, 3:6]
    zero = torch.zeros_like(w[:, 0])
    skew = torch.stack([zero, -w[:, 2], w[:, 1], w[:, 2], zero, -w[:, 0], -w[:, 1], w[:, 0], zero],
                       -1).reshape(-1, 3, 3)
    new = root.clone()
    new[:, :3, :3] = torch.linalg.matrix_exp(skew) @ root[:, :3, :3]
    new[:, :3, 3] = root[:, :3, 3] + step[:, :3]
    return q + step[:, 6:], new
