"""The two encoders: the object's point hierarchy and the hand's kinematic graph."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from ggn_bench.api import matrix_to_rot6d
from ggn_bench.graspgraphnet.config import ModelConfig
from ggn_bench.graspgraphnet.handgraph import EDGE_ATTR_DIM, HandGraph
from ggn_bench.graspgraphnet.hierarchy import ObjectBatch
from ggn_bench.graspgraphnet.layers import gather_rows, max_pool, mlp

OBJECT_IN_DIM = 7  # xyz, normal, curvature


# ---- object ---------------------------------------------------------------------------------------
class EdgeConv(nn.Module):
    """kNN message passing inside one level: max over neighbours of an MLP of
    (h_i, h_j, p_j - p_i), residual. The first linear is applied per point before the gather
    (linear maps commute with the gather and the offset, so this equals the MLP on the
    concatenation at 1/k of the cost)."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.src, self.dst = nn.Linear(width, width), nn.Linear(width, width, bias=False)
        self.rel = nn.Linear(3, width, bias=False)
        self.out = nn.Linear(width, width)
        self.norm = nn.LayerNorm(width)

    def forward(self, h: torch.Tensor, pos: torch.Tensor, knn: torch.Tensor) -> torch.Tensor:
        r = self.rel(pos)
        m = gather_rows(self.src(h) + r, knn) + (self.dst(h) - r).unsqueeze(2)  # (O, n, k, C)
        return self.norm(h + self.out(max_pool(torch.nn.functional.silu(m), 2)))


class SetAbstraction(nn.Module):
    """PointNet++ grouping: each centre pools an MLP of its previous-level neighbours'
    features and offsets."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.feat, self.rel = nn.Linear(c_in, c_out), nn.Linear(3, c_out, bias=False)
        self.post = mlp([c_out, c_out, c_out])
        self.norm = nn.LayerNorm(c_out)

    def forward(self, h_prev: torch.Tensor, pos_prev: torch.Tensor, pos: torch.Tensor,
                group: torch.Tensor) -> torch.Tensor:
        m = gather_rows(self.feat(h_prev) + self.rel(pos_prev), group) - self.rel(pos).unsqueeze(2)
        return self.norm(self.post(max_pool(torch.nn.functional.silu(m), 2)))


@dataclass
class ObjectEncoding:
    """Per-object features (O objects); samples refer to them by index."""

    fine_pos: torch.Tensor  # (O, 64, 3) scaled units
    fine: torch.Tensor  # (O, 64, H)
    coarse_pos: torch.Tensor  # (O, 32, 3)
    coarse: torch.Tensor  # (O, 32, H)
    global_: torch.Tensor  # (O, H)


class ObjectEncoder(nn.Module):
    """1024 -> 256 -> 64 -> 32 points by FPS; set abstraction between levels and kNN message
    passing within each; the 64-point level gives the fine features, the 32-point level the
    coarse ones and their mean the global descriptor."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        w = cfg.level_width
        self.cfg = cfg
        self.stem = mlp([OBJECT_IN_DIM, w[0], w[0]])
        self.down = nn.ModuleList([SetAbstraction(w[i - 1], w[i]) for i in range(1, len(w))])
        self.within = nn.ModuleList([EdgeConv(c) for c in w])
        self.to_hidden = nn.ModuleDict({
            "fine": nn.Linear(w[cfg.fine_level], cfg.hidden),
            "coarse": nn.Linear(w[cfg.coarse_level], cfg.hidden),
        })
        self.global_mlp = mlp([cfg.hidden, cfg.hidden, cfg.hidden])

    def forward(self, batch: ObjectBatch) -> ObjectEncoding:
        h = self.within[0](self.stem(batch.features), batch.positions[0], batch.knn[0])
        feats = [h]
        for level in range(1, len(self.cfg.levels)):
            h = self.down[level - 1](h, batch.positions[level - 1], batch.positions[level], batch.group[level])
            h = self.within[level](h, batch.positions[level], batch.knn[level])
            feats.append(h)
        fine = self.to_hidden["fine"](feats[self.cfg.fine_level])
        coarse = self.to_hidden["coarse"](feats[self.cfg.coarse_level])
        return ObjectEncoding(batch.positions[self.cfg.fine_level], fine, batch.positions[self.cfg.coarse_level],
                              coarse, self.global_mlp(coarse.mean(dim=1)))


# ---- robot ------------------------------------------------------------------------------------------
class LinkPointNet(nn.Module):
    """Shared PointNet over each link's 64 surface points (link frame): a shape code per link.
    It does not depend on q, so it is computed once per hand per forward pass."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.point = mlp([3, 64, hidden, hidden])
        self.post = nn.Linear(hidden, hidden)
        self.empty = nn.Parameter(torch.zeros(hidden))  # links without geometry

    def forward(self, points: torch.Tensor, has_points: torch.Tensor) -> torch.Tensor:
        code = self.post(max_pool(self.point(points), 1))
        return torch.where(has_points[:, None] > 0, code, self.empty.expand_as(code))


class KinematicLayer(nn.Module):
    """Message passing over the kinematic edges in both directions (parent -> child and
    child -> parent), messages conditioned on the joint attributes (type, axis, limits, fixed
    transform). Node projections are computed once per node and gathered per edge; the
    aggregation is a product with the hand's (N, E) incidence matrices."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.hidden = hidden
        self.node = nn.Linear(hidden, 4 * hidden)  # down-source, down-target, up-source, up-target
        self.edge = nn.Linear(hidden, 2 * hidden, bias=False)
        self.update = mlp([3 * hidden, hidden, hidden])
        self.norm = nn.LayerNorm(hidden)

    def forward(self, h: torch.Tensor, hg: HandGraph, edge_emb: torch.Tensor) -> torch.Tensor:
        ds, dd, us, ud = self.node(h).chunk(4, dim=-1)
        e_down, e_up = self.edge(edge_emb).chunk(2, dim=-1)
        par, chi = hg.edge_parent, hg.edge_child
        # (B, E, H), to the child
        m_down = torch.nn.functional.silu(ds.index_select(1, par) + dd.index_select(1, chi) + e_down)
        m_up = torch.nn.functional.silu(us.index_select(1, chi) + ud.index_select(1, par) + e_up)  # to the parent
        agg_down = torch.matmul(hg.to_child.to(h.dtype), m_down)  # (B, N, H): each child's one message
        agg_up = torch.matmul(hg.to_parent.to(h.dtype), m_up)  # mean over a node's children
        return self.norm(h + self.update(torch.cat([h, agg_down, agg_up], dim=-1)))


@dataclass
class HandContext:
    """Per-hand network inputs that do not depend on the grasp state."""

    link_code: torch.Tensor  # (N, H)
    edge_emb: torch.Tensor  # (E, H)


@dataclass
class RobotState:
    """The hand at the current flow state, in the object frame."""

    h: torch.Tensor  # (B, N, H) node embeddings
    node_pos: torch.Tensor  # (B, N, 3) scaled units


class RobotEncoder(nn.Module):
    """Node features from FK at the current state, projected, then kinematic message passing."""

    DEPTH_DIM = 16

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        H = cfg.hidden
        self.cfg = cfg
        self.links = LinkPointNet(H)
        self.depth = nn.Embedding(cfg.max_depth, self.DEPTH_DIM)
        self.edge_mlp = mlp([EDGE_ATTR_DIM, H, H])
        self.project = mlp([H + 3 + 6 + self.DEPTH_DIM + 1 + 1, H, H])
        self.layers = nn.ModuleList([KinematicLayer(H) for _ in range(cfg.kinematic_layers)])

    def context(self, hg: HandGraph) -> HandContext:
        return HandContext(self.links(hg.node_points, hg.node_has_points), self.edge_mlp(hg.edge_attr))

    def forward(self, hg: HandGraph, ctx: HandContext, palm_T: torch.Tensor, q: torch.Tensor) -> RobotState:
        """palm_T (B, 4, 4) in metres, q (B, J) radians; node positions come out scaled."""
        B = q.shape[0]
        R, t = hg.forward_kinematics(q, hg.root_from_palm(palm_T))
        t = t * self.cfg.translation_scale
        depth = self.depth(hg.node_depth.clamp_max(self.cfg.max_depth - 1))
        feats = torch.cat([
            ctx.link_code.expand(B, -1, -1), t, matrix_to_rot6d(R),
            depth.expand(B, -1, -1), hg.node_tip.expand(B, -1).unsqueeze(-1),
            hg.node_joint_values(q).unsqueeze(-1)], dim=-1)
        h = self.project(feats)
        for layer in self.layers:
            h = layer(h, hg, ctx.edge_emb)
        return RobotState(h, t)
