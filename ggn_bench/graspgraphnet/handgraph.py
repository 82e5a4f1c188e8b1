"""A hand's kinematic graph as tensors, and forward kinematics over that graph.

The network never sees a hand name: everything it knows about a hand (node set, edges and
their joint attributes, link surface points, which node carries which actuated joint) is a
:class:`HandGraph` built from :class:`~ggn_bench.hands.model.HandModel`. FK runs the hand's shared
core (:mod:`ggn_bench.hands.chain`) over the graph's nodes, fewer than the URDF's links: one
Rodrigues call for all edges and one matrix product per tree depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ggn_bench.api import JOINT_TYPES, Chain, HandModel, build_chain, matrix_to_rot6d

EDGE_ATTR_DIM = len(JOINT_TYPES) + 3 + 2 + 3 + 6  # type one-hot, axis, limits, origin xyz + 6D


@dataclass
class HandGraph:
    """Constant tensors of one hand (one device and dtype)."""

    name: str
    dof: int
    num_nodes: int
    palm_hub: int
    edge_parent: torch.Tensor  # (E,)
    edge_child: torch.Tensor  # (E,)
    edge_attr: torch.Tensor  # (E, EDGE_ATTR_DIM)
    node_depth: torch.Tensor  # (N,) long
    node_tip: torch.Tensor  # (N,) float 0/1
    node_points: torch.Tensor  # (N, P, 3) link frame, scaled units
    node_has_points: torch.Tensor  # (N,) float 0/1 (links without geometry have zeros)
    node_edge: torch.Tensor  # (N,) index of the node's parent edge, -1 for the root
    actuated_child: torch.Tensor  # (J,) node carrying each actuated joint
    lower: torch.Tensor  # (J,) radians
    upper: torch.Tensor  # (J,)
    open_q: torch.Tensor  # (J,)
    palm: torch.Tensor  # (4, 4) root link -> canonical palm frame
    palm_inv: torch.Tensor  # (4, 4)
    edge_lower: torch.Tensor  # (E,) movable-joint limits, for normalised node joint values
    edge_upper: torch.Tensor  # (E,)
    to_child: torch.Tensor  # (N, E) 1 where the edge ends at the node
    to_parent: torch.Tensor  # (N, E) 1 / out-degree where the edge starts at the node
    chain: Chain  # FK over the nodes: joint e is edge e, frame n is node n (metres)

    @classmethod
    def from_hand(cls, hand: HandModel, translation_scale: float, device: torch.device | str = "cpu",
                  dtype: torch.dtype = torch.float32) -> HandGraph:
        g = hand.graph
        E, N = g.num_edges, g.num_nodes

        def t(a, dt=dtype):
            return torch.as_tensor(np.asarray(a), dtype=dt, device=device)

        etype = np.eye(len(JOINT_TYPES))[g.edge_type].reshape(E, len(JOINT_TYPES))
        origin_R = torch.as_tensor(g.edge_origin[:, :3, :3])
        attr = np.concatenate([
            etype, g.edge_axis, g.edge_limits, g.edge_origin[:, :3, 3] * translation_scale,
            matrix_to_rot6d(origin_R).numpy().reshape(E, 6)], axis=1)
        child_node = g.edge_index[1]
        node_edge = np.full(N, -1)
        node_edge[child_node] = np.arange(E)
        actuated_child = np.full(hand.dof, -1)
        for n, a in enumerate(g.node_actuated_index):
            if a >= 0:
                actuated_child[a] = n
        if (actuated_child < 0).any():
            missing = [hand.actuated_joint_names[j] for j in np.flatnonzero(actuated_child < 0)]
            raise ValueError(f"{hand.name}: actuated joints without a graph node: {', '.join(missing)}")
        to_child = np.zeros((N, E))
        to_child[child_node, np.arange(E)] = 1
        to_parent = np.zeros((N, E))
        to_parent[g.edge_index[0], np.arange(E)] = 1
        to_parent /= to_parent.sum(1, keepdims=True).clip(1)
        has_pts = np.abs(g.node_points).sum(axis=(1, 2)) > 0
        return cls(
            name=hand.name, dof=hand.dof, num_nodes=N, palm_hub=int(g.palm_hub),
            edge_parent=t(g.edge_index[0], torch.long), edge_child=t(child_node, torch.long),
            edge_attr=t(attr), node_depth=t(g.node_depth, torch.long), node_tip=t(g.node_is_fingertip),
            node_points=t(g.node_points * translation_scale), node_has_points=t(has_pts),
            node_edge=t(node_edge, torch.long), actuated_child=t(actuated_child, torch.long),
            lower=t(hand.lower), upper=t(hand.upper), open_q=t(hand.open_q),
            palm=t(hand.spec.palm_transform), palm_inv=t(np.linalg.inv(hand.spec.palm_transform)),
            edge_lower=t(g.edge_limits[:, 0]), edge_upper=t(g.edge_limits[:, 1]),
            to_child=t(to_child), to_parent=t(to_parent), chain=node_chain(hand).to(dtype, device),
        )

    # ---- joint space ----------------------------------------------------------------------
    def normalize_q(self, q: torch.Tensor) -> torch.Tensor:
        span = (self.upper - self.lower).clamp_min(1e-9)
        return torch.where(self.upper - self.lower > 1e-9, 2 * (q - self.lower) / span - 1, torch.zeros_like(q))

    def denormalize_q(self, qn: torch.Tensor) -> torch.Tensor:
        return self.lower + (qn + 1) * 0.5 * (self.upper - self.lower)

    def edge_values(self, q: torch.Tensor) -> torch.Tensor:
        """Joint value of every edge (B, E), mimic joints resolved, 0 on fixed edges."""
        return self.chain.joint_values(self.chain.full_q(q))

    def node_joint_values(self, q: torch.Tensor) -> torch.Tensor:
        """(B, N): each node's parent-joint value normalised to [-1, 1] by its limits, 0 if none."""
        v = self.edge_values(q)
        span = self.edge_upper - self.edge_lower
        vn = torch.where(span > 1e-9, 2 * (v - self.edge_lower) / span.clamp_min(1e-9) - 1, torch.zeros_like(v))
        out = vn.new_zeros(q.shape[0], self.num_nodes)
        return out.index_copy(1, self.edge_child, vn)

    # ---- kinematics -----------------------------------------------------------------------
    def forward_kinematics(self, q: torch.Tensor, root_T: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Node rotations (B, N, 3, 3) and positions (B, N, 3) for joints q (B, J) and root
        poses root_T (B, 4, 4), same order as ``HandModel.node_frames``."""
        return self.chain.forward_kinematics(self.chain.full_q(q), root_T)

    def root_from_palm(self, palm_T: torch.Tensor) -> torch.Tensor:
        return palm_T @ self.palm_inv


def node_chain(hand: HandModel) -> Chain:
    """The hand's FK chain over its graph nodes: one joint per edge, with the geometry-free links
    behind fixed joints already folded into the edge origins."""
    g = hand.graph
    return build_chain(
        parent=g.edge_index[0], child=g.edge_index[1], origin=g.edge_origin, axis=g.edge_axis,
        joint_type=g.edge_type, movable=g.node_movable_index[g.edge_index[1]],
        mimic=hand.chain.mimic, mimic_offset=hand.chain.mimic_offset,
    )
