"""TRO-Grasp's DDPM objective and its low-noise DDIM sampler (``TRO:model/tro_graph.py``).

Training (``:283-332``, docs/baselines.md 2.3): every sample is replicated ``n_t_training``
times with its own t ~ U{0..M-1}; translation and rotation are noised separately
(x_t = sqrt(a_bar) x_0 + sqrt(1 - a_bar) eps), the link embedding is not; the edges are built
from the noisy poses; the loss is the masked MSE on eps_trans plus the one on eps_rot (weights
1 and 1), each per-node mean over its 3 channels, summed over real links / (their count + 1e-8).

Sampling (``:369-505``, 2.4), unconditioned: x_T ~ N(0, I) on all link nodes, DDIM at
t = M-1, M-1-M/S, ..., with per step x_0 = (x_t - sqrt(1 - a_t) eps) / sqrt(a_t) (no clipping),
sigma = eta sqrt((1 - a_prev) / (1 - a_t) (1 - a_t / a_prev)),
x_prev = sqrt(a_prev) x_0 + sqrt(1 - a_prev - sigma^2) eps + lambda sigma z (lambda = 0.2: the
non-standard low-temperature step; a_prev = 1 and z = 0 on the last step); the edges rebuilt
after every step; translations de-normalised at the end (t scale + centroid).

Palm-conditioned (``:507-663``): start at the DDIM step nearest t* (the t whose 1 - a_bar is
closest to (rotation_error / 1.596)^2); rotations start at sqrt(a) r_init + sqrt(1 - a) eps and
translations at sqrt(1 - a) eps; at every step all predicted x_0 rotations are turned by
Exp(s log(R_init,palm R_cur,palm^-1)) with s = rate sin(pi/2 (i + 1) / S), and eps_rot is
re-derived from the turned x_0.

Deviation: every draw comes from the caller's ``torch.Generator`` (upstream: numpy's and torch's
global generators); SO(3) exp/log are :mod:`baselines.tro_grasp.se3`'s, not theseus'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from baselines.tro_grasp.network import TROGraspNet
from baselines.tro_grasp.se3 import graph_edges, so3_exp, so3_log


@dataclass
class GraphBatch:
    """A batch of graphs' fixed parts: object clouds and link nodes (padded to max_link_node)."""

    object_pc: Tensor  # (B, N, 3) object frame
    link_feats: Tensor  # (B, L, E) BPS features, zero on padded links
    mask: Tensor  # (B, L) bool, real links
    target: Tensor | None = None  # (B, L, 6) [t (object frame), rotvec], training only


def _randn(shape: tuple[int, ...] | torch.Size, gen: torch.Generator, like: Tensor) -> Tensor:
    """N(0, 1) from ``gen`` (a CPU generator), moved to ``like``'s device: the same draws on any device."""
    return torch.randn(tuple(shape), generator=gen, dtype=like.dtype).to(like.device)


def ddim_timesteps(M: int, steps: int) -> Tensor:
    """M-1, M-1-M/steps, ..., as ``torch.arange(M - 1, -1, -M // steps)`` (``:399-400``)."""
    return torch.arange(M - 1, -1, -(M // steps), dtype=torch.long)


def ddim_step(x_t: Tensor, eps: Tensor, a_t: Tensor, a_prev: Tensor, eta: float, noise_lambda: float,
              z: Tensor) -> tuple[Tensor, Tensor]:
    """One upstream DDIM step: (x_prev, x_0)."""
    x0 = (x_t - (1 - a_t).sqrt() * eps) / a_t.sqrt()
    sigma = eta * torch.sqrt((1 - a_prev) / (1 - a_t) * (1 - a_t / a_prev))
    x_prev = a_prev.sqrt() * x0 + torch.sqrt(1 - a_prev - sigma ** 2) * eps + sigma * z * noise_lambda
    return x_prev, x0


def _denoise(model: TROGraspNet, nodes: Tensor, embeds: Tensor, trans: Tensor, rot: Tensor, t: Tensor) -> Tensor:
    pose = torch.cat([trans, rot], -1)
    e_or, e_rr = graph_edges(pose, nodes[..., :3])
    return model.denoiser(nodes, torch.cat([pose, embeds], -1), e_or, e_rr, t)


def training_loss(model: TROGraspNet, batch: GraphBatch, gen: torch.Generator, eps: float = 1e-8) -> dict[str, Tensor]:
    """The noise-prediction loss of one batch (``tro_graph.py:150-336``)."""
    cfg = model.cfg
    nodes, centroid, scale = model.object_nodes(batch.object_pc)
    target = batch.target
    trans = (target[..., :3] - centroid) / scale
    embeds = model.link_embeddings(batch.link_feats, batch.mask)
    B, L, _ = target.shape
    n_t = cfg.n_t_training

    def rep(x: Tensor) -> Tensor:
        return x.unsqueeze(1).expand(B, n_t, *x.shape[1:]).reshape(B * n_t, *x.shape[1:])

    t = torch.randint(0, cfg.diffusion_steps, (B * n_t,), generator=gen).to(target.device)
    trans0, rot0 = rep(trans * batch.mask.unsqueeze(-1)), rep(target[..., 3:] * batch.mask.unsqueeze(-1))
    eta_trans = _randn(trans0.shape, gen, trans0)
    eta_rot = _randn(rot0.shape, gen, rot0)
    a = model.alpha_bars[t][:, None, None]
    noisy_trans = a.sqrt() * trans0 + (1 - a).sqrt() * eta_trans
    noisy_rot = a.sqrt() * rot0 + (1 - a).sqrt() * eta_rot
    pred = _denoise(model, rep(nodes), rep(embeds), noisy_trans, noisy_rot, t)
    m = rep(batch.mask).to(pred.dtype)
    denom = m.sum() + eps
    loss_trans = (((eta_trans - pred[..., :3]) ** 2).mean(-1) * m).sum() / denom
    loss_rot = (((eta_rot - pred[..., 3:]) ** 2).mean(-1) * m).sum() / denom
    total = cfg.trans_weight * loss_trans + cfg.rot_weight * loss_rot
    return {"total": total, "trans": loss_trans, "rot": loss_rot}


def palm_start_index(model: TROGraspNet, steps: Tensor) -> int:
    """The DDIM index nearest t* = argmin |1 - a_bar - (rotation_error / mu)^2| (``:341-345``)."""
    cfg = model.cfg
    target = torch.tensor(math.radians(cfg.palm_rotation_error_deg) / cfg.palm_mu).clamp_min(1e-8) ** 2
    t_star = int(torch.argmin(torch.abs((1.0 - model.alpha_bars) - target)))
    return int(torch.argmin(torch.abs(steps - t_star)))


@torch.no_grad()
def sample(model: TROGraspNet, batch: GraphBatch, gen: torch.Generator, init_rot: Tensor | None = None,
           palm_index: int | None = None) -> Tensor:
    """Link poses (B, L, 6) [t (object frame), rotvec].  With ``init_rot`` (B, L, 3) (the
    initial state's link rotation vectors, zero on padding) and ``palm_index``: palm-conditioned."""
    cfg = model.cfg
    nodes, centroid, scale = model.object_nodes(batch.object_pc)
    embeds = model.link_embeddings(batch.link_feats, batch.mask)
    B, L = batch.mask.shape
    steps = ddim_timesteps(cfg.diffusion_steps, cfg.ddim_steps)
    dt, dev = nodes.dtype, nodes.device
    conditioned = init_rot is not None
    start = palm_start_index(model, steps) if conditioned else 0
    if conditioned:
        a_s = model.alpha_bars[steps[start]]
        rot = a_s.sqrt() * init_rot + (1 - a_s).sqrt() * _randn((B, L, 3), gen, nodes)
        trans = (1 - a_s).sqrt() * _randn((B, L, 3), gen, nodes)
    else:
        trans = _randn((B, L, 3), gen, nodes)
        rot = _randn((B, L, 3), gen, nodes)
    for i in range(start, len(steps)):
        step = int(steps[i])
        eps = _denoise(model, nodes, embeds, trans, rot, torch.full((B,), step, dtype=torch.long, device=dev))
        eps_t, eps_r = eps[..., :3], eps[..., 3:]
        a_t = model.alpha_bars[step]
        last = i == len(steps) - 1
        a_prev = torch.tensor(1.0, dtype=dt, device=dev) if last else model.alpha_bars[steps[i + 1]]
        if conditioned:
            eps_r = _palm_guidance(rot, eps_r, a_t, init_rot[:, palm_index], palm_index,
                                   cfg.interpolation_rate * math.sin(0.5 * math.pi * (i + 1) / cfg.ddim_steps))
        z_t = torch.zeros_like(trans) if last else _randn((B, L, 3), gen, nodes)
        z_r = torch.zeros_like(rot) if last else _randn((B, L, 3), gen, nodes)
        trans, _ = ddim_step(trans, eps_t, a_t, a_prev, cfg.ddim_eta, cfg.noise_lambda, z_t)
        rot, _ = ddim_step(rot, eps_r, a_t, a_prev, cfg.ddim_eta, cfg.noise_lambda, z_r)
    return torch.cat([trans * scale + centroid, rot], -1)


def _palm_guidance(x_t_rot: Tensor, eps_rot: Tensor, a_t: Tensor, palm_init_rot: Tensor, palm_index: int,
                   s: float) -> Tensor:
    """eps_rot re-derived after turning every link's x_0 rotation by Exp(s log(R_init R_cur^-1)),
    R_cur the palm's x_0 rotation (``tro_graph.py:566-599``; the 75 deg clip is unused upstream)."""
    x0 = (x_t_rot - (1 - a_t).sqrt() * eps_rot) / a_t.sqrt()
    R_all = so3_exp(x0)  # (B, L, 3, 3)
    R_err = so3_exp(palm_init_rot) @ R_all[:, palm_index].mT
    R_delta = so3_exp(s * so3_log(R_err))
    turned = so3_log(R_delta.unsqueeze(1) @ R_all)
    return (x_t_rot - a_t.sqrt() * turned) / (1 - a_t).sqrt()
