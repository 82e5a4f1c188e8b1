"""DexGraspNet's annealed optimiser: preconditioned Langevin-style steps with Metropolis accepts.

Each step moves every grasp state along its energy gradient, scaled per coordinate by an
RMSProp-style running average of the squared batch gradient, and re-draws each contact index
with probability ``switch_possibility``; a proposal replaces the state when
``u < exp((E_old - E_new) / T)`` for u ~ U(0, 1), so uphill moves pass while the temperature T
is high. Step size and temperature decay geometrically with their periods. Joint angles are
projected back into their limits after every step, so every stored grasp is executable.

The parameters are DexGraspNet's; only ``steps`` is far shorter (synthesis uses 150, against
6000), which leaves the chain hot: on the benchmark's protocol the hot, short chain followed by
finger settling validates more grasps per CPU-minute than a cooled one (see docs/data.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from ggn_bench.data.energy import TERMS, ContactSlots, Energy


@dataclass(frozen=True)
class AnnealingParams:
    steps: int = 300
    step_size: float = 0.005
    stepsize_period: int = 50
    starting_temperature: float = 18.0
    temperature_decay: float = 0.95
    annealing_period: int = 30
    switch_possibility: float = 0.5
    mu: float = 0.98
    per_candidate: bool = False  # RMS gradient scaling per grasp instead of over the batch


@dataclass
class AnnealResult:
    pose: torch.Tensor  # (B, 9 + J) accepted states after the last step
    contacts: torch.Tensor  # (B, n)
    energy: Energy  # of the accepted states
    history: np.ndarray  # (steps + 1, 1 + len(TERMS)): batch mean of total and each term
    accept_rate: float


EnergyFn = Callable[[torch.Tensor, torch.Tensor], Energy]


def _evaluate(fn: EnergyFn, pose: torch.Tensor, contacts: torch.Tensor) -> tuple[Energy, torch.Tensor]:
    pose = pose.detach().requires_grad_(True)
    e = fn(pose, contacts)
    (grad,) = torch.autograd.grad(e.total.sum(), pose)
    return Energy(e.total.detach(), {k: v.detach() for k, v in e.terms.items()}), grad


def _record(e: Energy) -> list[float]:
    return [float(e.total.mean())] + [float(e.terms[k].mean()) for k in TERMS]


def anneal(fn: EnergyFn, pose: torch.Tensor, contacts: torch.Tensor, slots: ContactSlots,
           lower: torch.Tensor, upper: torch.Tensor, params: AnnealingParams = AnnealingParams(),
           generator: torch.Generator | None = None) -> AnnealResult:
    """Minimise ``fn`` over states ``pose`` (B, 9 + J) and contact indices (B, n).

    ``slots`` says which candidates each index may be re-drawn from.
    ``lower``/``upper`` bound the joint columns (9:). Deterministic for a seeded ``generator``."""
    g = generator or torch.Generator().manual_seed(0)
    B, n = contacts.shape
    if slots.n != n:
        raise ValueError(f"contacts have {n} columns but the slots define {slots.n}")
    pose = pose.detach().clone()
    pose[:, 9:] = torch.minimum(torch.maximum(pose[:, 9:], lower), upper)
    energy, grad = _evaluate(fn, pose, contacts)
    ema = torch.zeros(pose.shape if params.per_candidate else pose.shape[1:], dtype=pose.dtype)
    history = [_record(energy)]
    accepted = 0
    for step in range(params.steps):
        s = params.step_size * params.mu ** (step // params.stepsize_period)
        temperature = params.starting_temperature * params.temperature_decay ** (step // params.annealing_period)
        g2 = grad * grad if params.per_candidate else (grad * grad).mean(0)
        ema = params.mu * g2 + (1 - params.mu) * ema
        new_pose = pose - s * grad / (ema.sqrt() + 1e-6)
        new_pose[:, 9:] = torch.minimum(torch.maximum(new_pose[:, 9:], lower), upper)
        switch = torch.rand(B, n, generator=g) < params.switch_possibility
        new_contacts = torch.where(switch, slots.draw(B, g), contacts)
        new_energy, new_grad = _evaluate(fn, new_pose, new_contacts)
        u = torch.rand(B, generator=g, dtype=pose.dtype)
        accept = u < torch.exp((energy.total - new_energy.total) / temperature)
        accepted += int(accept.sum())
        a = accept[:, None]
        pose = torch.where(a, new_pose, pose)
        contacts = torch.where(a, new_contacts, contacts)
        grad = torch.where(a, new_grad, grad)
        energy = Energy(torch.where(accept, new_energy.total, energy.total),
                        {k: torch.where(accept, new_energy.terms[k], energy.terms[k]) for k in TERMS})
        history.append(_record(energy))
    return AnnealResult(pose, contacts, energy, np.array(history), accepted / max(1, B * params.steps))
