"""Small building blocks shared by the encoders, the fusion and the heads."""

from __future__ import annotations

import math

import torch
from torch import nn


def mlp(sizes: list[int], final_act: bool = False) -> nn.Sequential:
    """Linear layers with SiLU between them (and after the last one if ``final_act``)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or final_act:
            layers.append(nn.SiLU())
    return nn.Sequential(*layers)


def sinusoidal_embedding(t: torch.Tensor, dim: int, max_period: float = 1000.0) -> torch.Tensor:
    """(B,) times in [0, 1] to (B, dim) sin/cos features (the diffusion-model embedding)."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    args = (t.float()[:, None] * 1000.0) * freqs[None]
    return torch.cat([torch.sin(args), torch.cos(args)], dim=-1)


def gather_rows(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Batched row gather: x (O, n, C), idx (O, ...) into dim 1 -> (O, ..., C)."""
    n_obj, n, C = x.shape
    offset = (torch.arange(n_obj, device=x.device) * n).view(n_obj, *([1] * (idx.ndim - 1)))
    return x.reshape(n_obj * n, C).index_select(0, (idx + offset).reshape(-1)).reshape(*idx.shape, C)


def gather_by_sample(x: torch.Tensor, sample_obj: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Rows of per-object tensors for per-sample indices: x (O, n, C), sample_obj (B,),
    idx (B, ...) into n -> (B, ..., C), without materialising a per-sample copy of x."""
    n_obj, n, C = x.shape
    flat = sample_obj.view(-1, *([1] * (idx.ndim - 1))) * n + idx
    return x.reshape(n_obj * n, C).index_select(0, flat.reshape(-1)).reshape(*idx.shape, C)


def max_pool(x: torch.Tensor, dim: int) -> torch.Tensor:
    """Max over ``dim``: ``amax`` without autograd (faster), ``max`` with it (its backward, a
    scatter through the arg-max indices, is much cheaper than ``amax``'s)."""
    return x.max(dim=dim).values if torch.is_grad_enabled() else x.amax(dim=dim)
