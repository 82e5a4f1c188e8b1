"""Fusion of hand and object: cross-attention to the coarse object features, then message
passing along dynamic world edges (each link <- its k nearest fine object points)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ggn_bench.graspgraphnet.encoders import ObjectEncoding
from ggn_bench.graspgraphnet.layers import gather_by_sample, mlp


class CrossAttention(nn.Module):
    """Robot nodes query the 32 coarse object features (keys carry the point positions)."""

    def __init__(self, hidden: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.q = nn.Linear(hidden, hidden)
        self.kv = nn.Linear(hidden, 2 * hidden)
        self.pos = mlp([3, hidden, hidden])
        self.out = nn.Linear(hidden, hidden)
        self.norm1, self.norm2 = nn.LayerNorm(hidden), nn.LayerNorm(hidden)
        self.ffn = mlp([hidden, 2 * hidden, hidden])

    def keys_values(self, obj: ObjectEncoding) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-object keys and values (O, heads, 32, d): computed once per encoding."""
        n_obj, P, H = obj.coarse.shape
        k, v = self.kv(obj.coarse + self.pos(obj.coarse_pos)).chunk(2, dim=-1)
        shape = (n_obj, P, self.heads, H // self.heads)
        return k.reshape(shape).transpose(1, 2), v.reshape(shape).transpose(1, 2)

    def forward(self, h: torch.Tensor, kv: tuple[torch.Tensor, torch.Tensor], sample_obj: torch.Tensor) -> torch.Tensor:
        B, N, H = h.shape
        k, v = kv[0].index_select(0, sample_obj), kv[1].index_select(0, sample_obj)
        q = self.q(h).reshape(B, N, self.heads, H // self.heads).transpose(1, 2)
        a = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(B, N, H)
        h = self.norm1(h + self.out(a))
        return self.norm2(h + self.ffn(h))


def nearest_fine_points(node_pos: torch.Tensor, fine_pos: torch.Tensor, sample_obj: torch.Tensor,
                        k: int) -> torch.Tensor:
    """(B, N, k) indices of each node's k nearest fine object points (the world edges)."""
    d2 = torch.cdist(node_pos, fine_pos.index_select(0, sample_obj))  # (B, N, 64)
    return d2.topk(k, dim=-1, largest=False).indices


class WorldEdgeLayer(nn.Module):
    """Message from (object feature, robot embedding, displacement, distance) along each
    world edge, mean over a link's k edges, residual update.

    The message MLP's first linear is split by input: the object-feature and displacement
    terms are linear in per-point and per-node quantities (W d = W f_j - W p_i), so they are
    computed per fine point and per node, and only the distance term is formed per edge; the
    second linear commutes with the mean and runs per node."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.obj = nn.Linear(hidden, hidden)
        self.robot = nn.Linear(hidden, hidden, bias=False)
        self.disp = nn.Linear(3, hidden, bias=False)
        self.dist = nn.Parameter(torch.randn(hidden) * 0.5)
        self.msg = nn.Linear(hidden, hidden)
        self.update = mlp([2 * hidden, hidden, hidden])
        self.norm = nn.LayerNorm(hidden)

    def forward(self, h: torch.Tensor, node_pos: torch.Tensor, obj: ObjectEncoding, sample_obj: torch.Tensor,
                edges: torch.Tensor) -> torch.Tensor:
        dist = (gather_by_sample(obj.fine_pos, sample_obj, edges) - node_pos.unsqueeze(2)).norm(dim=-1, keepdim=True)
        point_term = self.obj(obj.fine) + self.disp(obj.fine_pos)  # (O, 64, H)
        node_term = self.robot(h) - self.disp(node_pos)  # (B, N, H)
        m = gather_by_sample(point_term, sample_obj, edges)  # (B, N, k, H), a fresh tensor: in-place is safe
        m = m.add_(node_term.unsqueeze(2)).addcmul_(dist.to(m.dtype), self.dist.to(m.dtype))
        agg = self.msg(F.silu(m, inplace=not torch.is_grad_enabled()).mean(dim=2))
        return self.norm(h + self.update(torch.cat([h, agg], dim=-1)))
