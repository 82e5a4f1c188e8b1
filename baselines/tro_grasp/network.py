"""TRO-Grasp's graph denoiser and the model that holds it (``TRO:model/denoiser.py``,
``model/tro_graph.py:18-339``; docs/baselines.md section 2.2 of the shared method notes).

Nodes: 25 object patches [centre (normalised), object scale, quantised 64-d feature] and 25
link nodes [translation (normalised), rotation vector, link embedding]; edges E_OR (link x
patch) and E_RR (link x link) are relative poses of the current noisy link poses
(:func:`baselines.tro_grasp.se3.graph_edges`).  Each input is split into blocks, one Linear per
block to the width, summed (``denoiser.py:251-266,312-325``): object [3, 1, 64], robot
[3, 3, 64] (upstream's config: only the first 64 of the 128 embedding channels are read), edges
[3, 3].  Six :class:`GraphLayer` s, the robot features of the input and every layer concatenated
into ``v_robot_wide_fc``, then one :class:`NaiveMLP` per output block on [feature, the noisy
3-vector] -> (eps_trans, eps_rot).

Upstream quirks kept because they change results: the sinusoidal embedding uses the even-j
frequencies for both sin and cos (``:301-310``); object nodes are re-bound from their initial
encoding in every layer and never updated; padded links take part in attention and pooling
(no masks, ``:1``); the RR edge update reuses the OR edge MLP (``:207``; ``rr_edge_out`` exists,
unused).  Parameter names follow upstream, so an upstream ``model_state`` maps one to one.

Exact re-arrangements (same values up to rounding): every Linear over a concatenation
[edge, t_embed] or [node_a, node_b, edge] is applied as the sum of its column blocks, so the
node terms are computed once per node instead of once per edge.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from baselines.tro_grasp.config import TROConfig
from baselines.tro_grasp.vqvae import VQVAE
from ggn_bench.api import count_parameters  # noqa: F401  (re-exported)


class NaiveMLP(nn.Module):
    """Linear + LayerNorm + LeakyReLU blocks; the output Linear reads the input and every block."""

    def __init__(self, z_dim: int, out_dim: int, hidden_dims: tuple[int, ...]) -> None:
        super().__init__()
        self.layers = nn.ModuleList()
        wide, c_in = z_dim, z_dim
        for c_out in hidden_dims:
            self.layers.append(nn.Sequential(nn.Linear(c_in, c_out), nn.LayerNorm(c_out), nn.LeakyReLU()))
            wide += c_out
            c_in = c_out
        self.out_fc0 = nn.Linear(wide, out_dim)

    def forward(self, x: Tensor) -> Tensor:
        feats = [x]
        for layer in self.layers:
            feats.append(layer(feats[-1]))
        return self.out_fc0(torch.cat(feats, -1))


def _mlp(d_in: int, d: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, d), nn.SiLU(), nn.Linear(d, d))


def _blocks(linear: nn.Linear, sizes: tuple[int, ...]) -> list[Tensor]:
    """The column blocks of ``linear.weight`` for an input concatenated from ``sizes``."""
    return list(torch.split(linear.weight, list(sizes), dim=1))


class GraphLayer(nn.Module):
    """One message-passing layer (``denoiser.py:41-211``): time binding, OR attention, RR attention."""

    def __init__(self, width: int, t_embed_dim: int, c_atten_head: int) -> None:
        super().__init__()
        w = width
        self.c_atten_head = c_atten_head
        self.v_object_binding_fc = nn.Sequential(nn.Linear(w + t_embed_dim, w), nn.SiLU())
        self.v_robot_binding_fc = nn.Sequential(nn.Linear(w + t_embed_dim, w), nn.SiLU())
        self.e_or_binding_fc = nn.Sequential(nn.Linear(w + t_embed_dim, w), nn.SiLU())
        self.e_rr_binding_fc = nn.Sequential(nn.Linear(w + t_embed_dim, w), nn.SiLU())
        for kind in ("or", "rr"):
            setattr(self, f"{kind}_query_fc", nn.Linear(w, w))
            setattr(self, f"{kind}_key_fc", nn.Linear(w, w))
            setattr(self, f"{kind}_value_fc", _mlp(3 * w, w))
            setattr(self, f"{kind}_r_self", nn.Sequential(nn.Linear(w, w), nn.SiLU()))
            setattr(self, f"{kind}_out", nn.Sequential(nn.Linear(2 * w, w), nn.SiLU()))
            setattr(self, f"{kind}_edge_out", _mlp(2 * w, w))

    @staticmethod
    def _bind(fc: nn.Sequential, x: Tensor, t: Tensor) -> Tensor:
        """SiLU(Linear([x, t])) for x (B, ..., w), t (B, T): the t block once per graph."""
        lin = fc[0]
        wx, wt = _blocks(lin, (x.shape[-1], t.shape[-1]))
        tt = F.linear(t, wt, lin.bias).reshape(t.shape[0], *([1] * (x.ndim - 2)), -1)
        return F.silu(F.linear(x, wx) + tt)

    def _attend(self, kind: str, r: Tensor, keys: Tensor, e: Tensor) -> tuple[Tensor, Tensor]:
        """Attention of links r (B, L, w) over keys (B, K, w) through edges e (B, L, K, w):
        the new link features (B, L, w) and the edge values (B, L, K, w)."""
        B, L, w = r.shape
        K, c = keys.shape[1], self.c_atten_head
        q = getattr(self, f"{kind}_query_fc")(r).reshape(B, L, w // c, c)
        k = getattr(self, f"{kind}_key_fc")(keys).reshape(B, K, w // c, c)
        logits = torch.einsum("blgc,bkgc->blkg", q, k) / math.sqrt(c * 3.0)
        attn = torch.softmax(logits, dim=2)  # over the keys
        vfc = getattr(self, f"{kind}_value_fc")
        w_key, w_link, w_edge = _blocks(vfc[0], (w, w, w))  # cat order: [key node, link, edge]
        hidden = (F.linear(e, w_edge, vfc[0].bias) + F.linear(keys, w_key).unsqueeze(1)
                  + F.linear(r, w_link).unsqueeze(2))
        value = vfc[2](F.silu(hidden))  # (B, L, K, w)
        agg = torch.einsum("blkg,blkgc->blgc", attn, value.reshape(B, L, K, w // c, c)).reshape(B, L, w)
        h = agg + getattr(self, f"{kind}_r_self")(r)
        pooled = h.amax(dim=1, keepdim=True).expand(-1, L, -1)
        return getattr(self, f"{kind}_out")(torch.cat([h, pooled], -1)), value

    @staticmethod
    def _edge_update(fc: nn.Sequential, value: Tensor, e: Tensor) -> Tensor:
        """fc([value, (mean over links + mean over keys of e) / 2]), the pooled block split."""
        w_v, w_p = _blocks(fc[0], (value.shape[-1], e.shape[-1]))
        pooled = (F.linear(e.mean(1, keepdim=True), w_p) + F.linear(e.mean(2, keepdim=True), w_p)) / 2
        return fc[2](F.silu(F.linear(value, w_v, fc[0].bias) + pooled))

    def forward(self, o: Tensor, r: Tensor, e_or: Tensor, e_rr: Tensor, t: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        o = self._bind(self.v_object_binding_fc, o, t)
        r = self._bind(self.v_robot_binding_fc, r, t)
        e_or = self._bind(self.e_or_binding_fc, e_or, t)
        e_rr = self._bind(self.e_rr_binding_fc, e_rr, t)
        r, or_value = self._attend("or", r, o, e_or)
        or_value = self._edge_update(self.or_edge_out, or_value, e_or)
        r, rr_value = self._attend("rr", r, r, e_rr)
        rr_value = self._edge_update(self.or_edge_out, rr_value, e_rr)  # upstream reuses or_edge_out (:207)
        return r, or_value, rr_value


def sinusoidal_embedding(n: int, d: int) -> Tensor:
    """Upstream's table (``denoiser.py:301-310``): column 2i is sin, 2i+1 cos, both at the
    frequency 10000^(-2 (2i) / d) (the even-j frequencies), float32."""
    wk = torch.tensor([1 / 10_000 ** (2 * j / d) for j in range(d)]).reshape(1, d)
    t = torch.arange(n).reshape(n, 1)
    emb = torch.zeros(n, d)
    emb[:, ::2] = torch.sin(t * wk[:, ::2])
    emb[:, 1::2] = torch.cos(t * wk[:, ::2])
    return emb


class GraphDenoiser(nn.Module):
    """eps_theta(V_O, noisy V_R, E_OR, E_RR, t) -> (B, L, 6) predicted noise on [trans, rot]."""

    def __init__(self, cfg: TROConfig) -> None:
        super().__init__()
        w = cfg.width
        self.V_object_dims = (3, 1, cfg.vq_dim)
        self.V_robot_dims = (3, 3, cfg.robot_embed_in)
        self.E_dims = (3, 3)
        self.register_buffer("t_embed", sinusoidal_embedding(cfg.diffusion_steps, cfg.t_embed_dim))
        self.V_object_in_layers = nn.ModuleList([nn.Linear(d, w) for d in self.V_object_dims])
        self.V_robot_in_layers = nn.ModuleList([nn.Linear(d, w) for d in self.V_robot_dims])
        self.E_or_in_layers = nn.ModuleList([nn.Linear(d, w) for d in self.E_dims])
        self.E_rr_in_layers = nn.ModuleList([nn.Linear(d, w) for d in self.E_dims])
        self.graph_layers = nn.ModuleList([GraphLayer(w, cfg.t_embed_dim, cfg.c_atten_head)
                                           for _ in range(cfg.num_layers)])
        self.v_robot_wide_fc = nn.Linear(w * (1 + cfg.num_layers), w)
        self.v_robot_output_module = nn.ModuleList([NaiveMLP(3 + w, 3, cfg.out_hidden) for _ in range(2)])

    @staticmethod
    def _encode(x: Tensor, dims: tuple[int, ...], layers: nn.ModuleList) -> Tensor:
        """Sum of one Linear per leading block of x (channels past sum(dims) are not read)."""
        out, cur = None, 0
        for d, layer in zip(dims, layers):
            y = layer(x[..., cur:cur + d])
            out = y if out is None else out + y
            cur += d
        return out

    def forward(self, V_O: Tensor, V_R: Tensor, E_OR: Tensor, E_RR: Tensor, t: Tensor) -> Tensor:
        t_emb = self.t_embed[t]
        o = self._encode(V_O, self.V_object_dims, self.V_object_in_layers)
        r = self._encode(V_R, self.V_robot_dims, self.V_robot_in_layers)
        e_or = self._encode(E_OR, self.E_dims, self.E_or_in_layers)
        e_rr = self._encode(E_RR, self.E_dims, self.E_rr_in_layers)
        feats = [r]
        for layer in self.graph_layers:
            r, e_or, e_rr = layer(o, r, e_or, e_rr, t_emb)
            feats.append(r)
        h = self.v_robot_wide_fc(torch.cat(feats, -1))
        return torch.cat([self.v_robot_output_module[i](torch.cat([h, V_R[..., 3 * i:3 * i + 3]], -1))
                          for i in range(2)], -1)


class TROGraspNet(nn.Module):
    """The VQ-VAE (frozen after pretraining), the link-token MLP, the denoiser and the schedule."""

    def __init__(self, cfg: TROConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.vqvae = VQVAE(cfg)
        E = cfg.link_embed_dim
        self.link_token_encoder = nn.Sequential(nn.Linear(E, E), nn.ReLU(inplace=True), nn.Linear(E, E))
        self.denoiser = GraphDenoiser(cfg)
        betas = torch.linspace(cfg.beta_min, cfg.beta_max, cfg.diffusion_steps)
        alphas = 1.0 - betas
        self.register_buffer("betas", betas)
        self.register_buffer("alphas", alphas)
        # tro_graph.py:137-140: one product per prefix (float32), as upstream
        self.register_buffer("alpha_bars", torch.stack([torch.prod(alphas[: i + 1]) for i in range(len(alphas))]))

    @staticmethod
    def normalize_pc(pc: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """(B, N, 3) -> (centred / max |coordinate|, centroid (B, 1, 3), scale (B, 1, 1)) (:120-131)."""
        centroid = pc.mean(dim=1, keepdim=True)
        x = pc - centroid
        scale = x.abs().amax(dim=1, keepdim=True).amax(dim=2, keepdim=True)
        return x / scale, centroid, scale

    def object_nodes(self, pc: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Object nodes (B, P, 3 + 1 + vq_dim), centroid, scale (``tro_graph.py:176-185``); no grad."""
        with torch.no_grad():
            normal, centroid, scale = self.normalize_pc(pc)
            tokens = self.vqvae.encode(normal)
            P = tokens["xyz"].shape[1]
            nodes = torch.cat([tokens["xyz"], scale.expand(-1, P, -1), tokens["z_q"]], -1)
        return nodes, centroid, scale

    def link_embeddings(self, feats: Tensor, mask: Tensor) -> Tensor:
        """The trained link tokens of BPS features (B, L, E), zero on padded links."""
        return self.link_token_encoder(feats) * mask.unsqueeze(-1).to(feats.dtype)


def build_model(cfg: TROConfig, seed: int = 0) -> TROGraspNet:
    """A freshly initialised network; the initialisation is seeded without touching the global RNG."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return TROGraspNet(cfg)

