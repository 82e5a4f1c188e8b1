"""Batched position IK: joints and a free root pose that put chosen link origins on targets.

DRO-Grasp and TRO-Grasp end by fitting the hand to predicted link poses through their
translations only (upstream ``utils/optimization.py:12-25`` keeps the translations; IK at
``:95-173``). Upstream's variables are 6 virtual root joints (prismatic xyz, Euler XYZ) plus
the hand joints; each of up to 64 iterations solves the linearised SOCP
min sum_k |p_k + J_k d - p*_k| subject to max(-0.5, lower - q) <= d <= min(0.5, upper - q)
with cvxpylayers, and stops when the batch-wide step norm is < 0.3 (``:169``).

Here, deviations (documented for the benchmark report):
- the step is damped Gauss-Newton (Levenberg-Marquardt, Marquardt scaling, per-sample damping
  with accept/reject) on the *squared* position error, and the box is enforced by clamping the
  step, not by a constrained solve: no cvxpy dependency, batched torch, CPU-fast;
- the root is a free rigid pose: translation steps plus rotation steps Exp(w) applied on the
  left (rotation about the root origin, world axes), instead of Euler virtual joints, so there
  is no gimbal lock and no bound on the root; the 0.5 per-step clamp applies to its 6 entries
  (metres, radians) as it does to upstream's virtual joints;
- the Jacobian is analytic (world-frame joint axes), the same quantity as upstream's
  ``jacobian()`` (``:28-92``), mimic joints folded into their leaders;
- a step that raises a sample's squared error is not taken (its damping grows instead);
  upstream always applies the SOCP step. The clamped box step gets a few active-set re-solves
  (``IKConfig.active_set_passes``) so that a joint held at a limit does not spoil the others.
The stopping rule is upstream's by default (norm of the proposed step over the whole batch,
root entries included as upstream's virtual joints are); ``IKConfig.tol`` adds a per-sample
stop on the largest target error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ggn_bench.api import JOINT_TYPES, HandModel

_FIXED, _PRISMATIC = JOINT_TYPES.index("fixed"), JOINT_TYPES.index("prismatic")


@dataclass(frozen=True)
class IKConfig:
    """Solver settings; the defaults are upstream's (64 iterations, 0.5 step box, stop < 0.3)."""

    max_iters: int = 64
    step_limit: float = 0.5  # per-entry bound on one step (rad, m), upstream's 0.5
    stop_step_norm: float | None = 0.3  # stop when |step| over the whole batch is below this
    tol: float | None = None  # freeze a sample once its largest target error (m) is below this
    damping: float = 1e-3  # initial Levenberg-Marquardt damping (relative to diag(J^T J))
    active_set_passes: int = 2  # re-solves with clamped entries held at their bounds (0: clamp only)


@dataclass(frozen=True)
class IKResult:
    """``q`` (B, J) within the joint limits, ``root_T`` (B, 4, 4) root-link poses, per-sample
    ``residual`` (B,) mean and ``max_error`` (B,) largest target distance (m), ``iterations``."""

    q: torch.Tensor
    root_T: torch.Tensor
    residual: torch.Tensor
    max_error: torch.Tensor
    iterations: int


class PositionIK:
    """Position IK for one hand and a fixed list of target frames (links of ``hand.link_names``,
    geometry-free tip frames included). Build once, :meth:`solve` many times."""

    def __init__(self, hand: HandModel, target_links: Sequence[int | str]) -> None:
        self.hand = hand
        names = hand.link_names
        self.frames = np.array([names.index(f) if isinstance(f, str) else int(f) for f in target_links])
        if len(self.frames) == 0 or self.frames.min() < 0 or self.frames.max() >= len(names):
            raise ValueError(f"{hand.name}: target_links must name 1..{len(names)} links of the hand")
        ch = hand.chain
        jt = ch.joint_type.numpy()
        moving = np.flatnonzero(jt != _FIXED)
        child, parent = ch.child.numpy(), ch.parent.numpy()
        up = dict(zip(child.tolist(), parent.tolist()))

        def ancestors(f: int) -> set[int]:
            out = {f}
            while f in up:
                f = up[f]
                out.add(f)
            return out

        anc = [ancestors(int(f)) for f in self.frames]
        self._child = torch.as_tensor(child[moving])
        self._axis = ch.axis[moving]  # (m, 3) unit, joint frame = child frame
        self._prismatic = torch.as_tensor(jt[moving] == _PRISMATIC)
        # (K, m): joint j moves frame k when its child frame is k or an ancestor of k
        self._moves = torch.as_tensor([[int(c) in a for c in child[moving]] for a in anc])
        self._mimic = ch.mimic[ch.movable[moving]]  # (m, A): d q_movable / d q
        self._frames_t = torch.as_tensor(self.frames)

    # ---- kinematics ---------------------------------------------------------------------
    def positions(self, q: torch.Tensor, root_T: torch.Tensor) -> torch.Tensor:
        """Target-frame origins (B, K, 3) at ``q`` (B, J) and root poses (B, 4, 4)."""
        return self.hand.forward_kinematics(q, root_T)[:, self._frames_t, :3, 3]

    def jacobian(self, q: torch.Tensor, root_T: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Positions (B, K, 3) and their Jacobian (B, K, 3, 6 + J) with respect to
        [root translation, root rotation vector (left, world axes), actuated joints]."""
        T = self.hand.forward_kinematics(q, root_T)
        dt, dev = q.dtype, q.device
        p = T[:, self._frames_t, :3, 3]  # (B, K, 3)
        Tc = T[:, self._child.to(dev)]  # (B, m, 4, 4)
        w = (Tc[..., :3, :3] @ self._axis.to(dev, dt).unsqueeze(-1)).squeeze(-1)  # (B, m, 3)
        o = Tc[..., :3, 3]
        lever = p.unsqueeze(2) - o.unsqueeze(1)  # (B, K, m, 3)
        w_b = w.unsqueeze(1).expand_as(lever)
        col = torch.where(self._prismatic.to(dev)[None, None, :, None], w_b, torch.cross(w_b, lever, dim=-1))
        col = col * self._moves.to(dev)[None, :, :, None]
        Jq = torch.einsum("bkmi,ma->bkia", col, self._mimic.to(dev, dt))  # (B, K, 3, J)
        B, K = p.shape[:2]
        eye = torch.eye(3, dtype=dt, device=dev).expand(B, K, 3, 3)
        d = p - root_T[:, None, :3, 3]  # d p / d w = -[d]_x, i.e. column i = e_i x d
        Jw = torch.cross(eye, d.unsqueeze(-2).expand(B, K, 3, 3), dim=-1).mT
        return p, torch.cat([eye, Jw, Jq], dim=-1)

    # ---- solver ---------------------------------------------------------------------------
    def solve(self, targets: torch.Tensor, q0: torch.Tensor, root0: torch.Tensor,
              config: IKConfig = IKConfig()) -> IKResult:
        """Fit ``q`` and the root pose from ``q0`` (B, J) (clamped into the limits) and ``root0``
        (B, 4, 4) so that the target frames' origins reach ``targets`` (B, K, 3)."""
        B, K = targets.shape[:2]
        lo, hi = check_inputs(self.hand, len(self.frames), targets, q0, root0)
        dt, dev = targets.dtype, targets.device
        q = torch.minimum(torch.maximum(q0.to(dt), lo), hi)
        root = root0.to(dt).clone()
        n = 6 + self.hand.dof
        lam = torch.full((B,), config.damping, dtype=dt, device=dev)
        active = torch.ones(B, dtype=torch.bool, device=dev)
        sl = config.step_limit
        steps = 0
        while steps < config.max_iters:
            p, J = self.jacobian(q, root)
            r = (p - targets).reshape(B, 3 * K)
            if config.tol is not None:
                active &= (p - targets).norm(dim=-1).amax(-1) >= config.tol
                if not active.any():
                    break
            steps += 1
            Jf = J.reshape(B, 3 * K, n)
            A = Jf.mT @ Jf
            g = (Jf.mT @ r.unsqueeze(-1)).squeeze(-1)
            diag = A.diagonal(dim1=-2, dim2=-1)
            floor = 1e-9 * diag.mean(-1, keepdim=True) + torch.finfo(dt).tiny
            Ad = A + torch.diag_embed(lam.unsqueeze(-1) * diag + floor)
            lower = torch.cat([torch.full((B, 6), -sl, dtype=dt, device=dev), torch.clamp(lo - q, min=-sl)], -1)
            upper = torch.cat([torch.full((B, 6), sl, dtype=dt, device=dev), torch.clamp(hi - q, max=sl)], -1)
            step = _box_step(Ad, g, lower, upper, config.active_set_passes) * active.unsqueeze(-1)
            q_new, root_new = self._apply(q, root, step, lo, hi)
            cost = (r * r).sum(-1)
            r_new = self.positions(q_new, root_new) - targets
            better = (r_new * r_new).sum((-1, -2)) < cost
            q = torch.where(better[:, None], q_new, q)
            root = torch.where(better[:, None, None], root_new, root)
            lam = torch.where(better, (lam / 3).clamp_min(1e-9), (lam * 5).clamp_max(1e9))
            if config.stop_step_norm is not None and step.norm() < config.stop_step_norm:
                break
        err = (self.positions(q, root) - targets).norm(dim=-1)
        return IKResult(q=q, root_T=root, residual=err.mean(-1), max_error=err.amax(-1), iterations=steps)

    @staticmethod
    def _apply(q: torch.Tensor, root: torch.Tensor, step: torch.Tensor, lo: torch.Tensor,
               hi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """q + step (clamped against rounding), root translated and rotated by Exp(w) on the left."""
        v, w = step[:, :3], step[:, 3:6]
        zero = torch.zeros_like(w[:, 0])
        skew = torch.stack([zero, -w[:, 2], w[:, 1], w[:, 2], zero, -w[:, 0], -w[:, 1], w[:, 0], zero],
                           -1).reshape(-1, 3, 3)
        new = root.clone()
        new[:, :3, :3] = torch.linalg.matrix_exp(skew) @ root[:, :3, :3]
        new[:, :3, 3] = root[:, :3, 3] + v
        q_new = torch.minimum(torch.maximum(q + step[:, 6:], lo), hi)
        return q_new, new


def check_inputs(hand: HandModel, frames: int, targets: torch.Tensor, q0: torch.Tensor,
                 root0: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Refuse targets, ``q0`` and ``root0`` of shapes a solver for ``frames`` target frames of
    ``hand`` cannot take (naming them), and give the joint limits in the targets' dtype and device."""
    B, K = targets.shape[:2]
    if K != frames:
        raise ValueError(f"targets has {K} frames, the solver was built for {frames}")
    if q0.shape != (B, hand.dof) or root0.shape != (B, 4, 4):
        raise ValueError(f"q0 must be (B, {hand.dof}) and root0 (B, 4, 4) for B = {B}, got "
                         f"{tuple(q0.shape)}, {tuple(root0.shape)}")
    lo = torch.as_tensor(hand.lower, dtype=targets.dtype, device=targets.device)
    hi = torch.as_tensor(hand.upper, dtype=targets.dtype, device=targets.device)
    return lo, hi


def _box_step(A: torch.Tensor, g: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor,
              passes: int) -> torch.Tensor:
    """Approximately min 0.5 d^T A d + g^T d over lower <= d <= upper (B batched): the
    unconstrained step clamped into the box, then ``passes`` re-solves of the free entries with
    the clamped ones held at their bounds (a few active-set rounds; a joint pushed against its
    limit then no longer spoils the other joints' steps)."""
    step = torch.minimum(torch.maximum(-torch.linalg.solve(A, g), lower), upper)
    for _ in range(passes):
        fixed = (step <= lower) | (step >= upper)
        if not fixed.any():
            break
        held = torch.where(fixed, step, torch.zeros_like(step))
        free = (~fixed).to(A.dtype)
        # rows and columns of held entries -> identity; their values move to the right-hand side
        A_ff = A * free.unsqueeze(-1) * free.unsqueeze(-2) + torch.diag_embed(1 - free)
        rhs = -(g + (A @ held.unsqueeze(-1)).squeeze(-1)) * free + held
        new = torch.linalg.solve(A_ff, rhs)
        step = torch.minimum(torch.maximum(new, lower), upper)
    return step


def solve_ik(hand: HandModel, target_links: Sequence[int | str], targets: torch.Tensor,
             q0: torch.Tensor, root0: torch.Tensor, config: IKConfig = IKConfig()) -> IKResult:
    """One-shot :class:`PositionIK` solve (build the solver once when solving repeatedly)."""
    return PositionIK(hand, target_links).solve(targets, q0, root0, config)
