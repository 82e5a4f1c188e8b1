"""GraspGraphNet: the velocity field v(x_t, t | hand graph, object) of the grasp flow.

Grasp state x = [t_palm (3, object frame, decimetres), R_palm 6D (6), q_norm (J)]. One
forward pass: FK of the hand at x_t -> robot node embeddings (kinematic message passing) ->
cross-attention to the coarse object features -> world-edge message passing to the fine
object points -> palm velocity (9) from the palm hub and one velocity per actuated joint from
its child link, both conditioned on the global object descriptor and the flow time.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ggn_bench.api import matrix_to_rot6d, rot6d_to_matrix
from ggn_bench.graspgraphnet.config import ModelConfig
from ggn_bench.graspgraphnet.encoders import (
    HandContext,
    ObjectEncoder,
    ObjectEncoding,
    RobotEncoder,
)
from ggn_bench.graspgraphnet.fusion import CrossAttention, WorldEdgeLayer, nearest_fine_points
from ggn_bench.graspgraphnet.handgraph import HandGraph
from ggn_bench.graspgraphnet.hierarchy import ObjectBatch
from ggn_bench.graspgraphnet.layers import mlp, sinusoidal_embedding

PALM_DIM = 9


@dataclass
class ObjectContext:
    """An object encoding plus what the fusion precomputes from it (once per object)."""

    enc: ObjectEncoding
    kv: tuple[torch.Tensor, torch.Tensor] | None


# ---- state <-> grasp -------------------------------------------------------------------------------
def state_from_grasp(hg: HandGraph, palm_T: torch.Tensor, q: torch.Tensor, scale: float) -> torch.Tensor:
    """(B, 4, 4) palm frames in metres and (B, J) radians -> states (B, 9 + J)."""
    return torch.cat([palm_T[:, :3, 3] * scale, matrix_to_rot6d(palm_T[:, :3, :3]), hg.normalize_q(q)], dim=-1)


def grasp_from_state(hg: HandGraph, x: torch.Tensor, scale: float,
                     clip: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """States -> palm frames (B, 4, 4) in metres (6D orthonormalised) and q (B, J) radians."""
    B = x.shape[0]
    T = torch.zeros(B, 4, 4, dtype=x.dtype, device=x.device)
    T[:, :3, :3] = rot6d_to_matrix(x[:, 3:9])
    T[:, :3, 3] = x[:, :3] / scale
    T[:, 3, 3] = 1
    qn = x[:, PALM_DIM:].clamp(-1, 1) if clip else x[:, PALM_DIM:]
    return T, hg.denormalize_q(qn)


class GraspGraphNet(nn.Module):
    """One network for every hand; the hand enters as a :class:`HandGraph`."""

    def __init__(self, cfg: ModelConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or ModelConfig()
        H = cfg.hidden
        self.object_encoder = ObjectEncoder(cfg)
        self.robot_encoder = RobotEncoder(cfg)
        self.cross_attention = CrossAttention(H, cfg.attention_heads) if cfg.cross_attention else None
        self.world_layers = (nn.ModuleList([WorldEdgeLayer(H) for _ in range(cfg.world_layers)])
                             if cfg.world_edges else None)
        # heads: the conditioning (global object descriptor, time) enters through its own
        # linear, computed once per sample and shared by the palm and all joints
        self.cond = nn.Linear(H + cfg.time_dim, 2 * H + H)
        self.palm_in = nn.Linear(H, 2 * H, bias=False)
        self.palm_head = mlp([2 * H, H, PALM_DIM])
        self.joint_in = nn.Linear(H, H, bias=False)
        self.joint_head = mlp([H, H, 1])

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    # ---- per object / per hand, once ---------------------------------------------------------------
    def encode_objects(self, batch: ObjectBatch) -> ObjectContext:
        enc = self.object_encoder(batch)
        kv = self.cross_attention.keys_values(enc) if self.cross_attention is not None else None
        return ObjectContext(enc, kv)

    def hand_context(self, hg: HandGraph) -> HandContext:
        return self.robot_encoder.context(hg)

    # ---- per flow step ------------------------------------------------------------------------------
    def world_edges(self, hg: HandGraph, hctx: HandContext, obj: ObjectContext, sample_obj: torch.Tensor,
                    x: torch.Tensor) -> torch.Tensor:
        """World edges (B, N, k) of state x: each link's nearest fine points at its FK position."""
        with torch.no_grad():
            palm_T, q = grasp_from_state(hg, x.float(), self.cfg.translation_scale)
            _, t = hg.forward_kinematics(q, hg.root_from_palm(palm_T))
            return nearest_fine_points(t * self.cfg.translation_scale, obj.enc.fine_pos, sample_obj, self.cfg.world_k)

    def forward(self, hg: HandGraph, hctx: HandContext, obj: ObjectContext, sample_obj: torch.Tensor,
                x: torch.Tensor, t: torch.Tensor, edges: torch.Tensor | None = None) -> torch.Tensor:
        """Velocity (B, 9 + J) at states x (B, 9 + J) and times t (B,); sample i belongs to
        object ``sample_obj[i]``. ``edges`` fixes the world edges (static-edge ablation);
        by default they are rebuilt from x."""
        cfg = self.cfg
        # FK and geometry in fp32 even under autocast
        with torch.autocast(device_type=x.device.type, enabled=False):
            palm_T, q = grasp_from_state(hg, x.float(), cfg.translation_scale)
        robot = self.robot_encoder(hg, hctx, palm_T, q)
        h = robot.h
        if self.cross_attention is not None:
            h = self.cross_attention(h, obj.kv, sample_obj)
        if self.world_layers is not None:
            if edges is None:
                edges = nearest_fine_points(robot.node_pos.detach(), obj.enc.fine_pos, sample_obj, cfg.world_k)
            for layer in self.world_layers:
                h = layer(h, robot.node_pos, obj.enc, sample_obj, edges)
        temb = sinusoidal_embedding(t, cfg.time_dim).to(h.dtype)
        cond = self.cond(torch.cat([obj.enc.global_.index_select(0, sample_obj), temb], dim=-1))
        c_palm, c_joint = cond.split([2 * cfg.hidden, cfg.hidden], -1)
        v_palm = self.palm_head(F.silu(self.palm_in(h[:, hg.palm_hub]) + c_palm))
        joint_h = F.silu(self.joint_in(h.index_select(1, hg.actuated_child)) + c_joint.unsqueeze(1))
        v_q = self.joint_head(joint_h).squeeze(-1)
        return torch.cat([v_palm, v_q], dim=-1)
