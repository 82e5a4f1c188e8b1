"""The shared FK core (hands.chain): both users reproduce a joint-by-joint reference bit for bit.

The reference composes one joint at a time, parents before children, with the same
floating-point operations per frame as the batched core (Rodrigues, then 3x3 products as
batched matmuls), so any difference is a bug in the levels, slots or constants, never
rounding. Its constants come from the URDF (HandModel) or the graph's folded edges
(HandGraph), not from the chain under test.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
import yourdfpy

from ggn_bench.geometry import axis_angle_to_matrix, pose_to_matrix
from ggn_bench.graspgraphnet.handgraph import HandGraph
from ggn_bench.hands import hand_names, load_hand
from ggn_bench.hands.chain import JOINT_TYPES

ALL_HANDS = hand_names("all")
DTYPES = (torch.float64, torch.float32)


def _reference_frames(parent, child, origin, axis, kind, values, root_T):
    """Frames (B, F, 3, 3), (B, F, 3): T_child = T_parent @ origin @ motion(value), joint by joint."""
    B, F = values.shape[0], len(child) + 1
    dt = values.dtype
    R, t = [None] * F, [None] * F
    root = (set(range(F)) - set(child)).pop()
    R[root], t[root] = root_T[:, :3, :3], root_T[:, :3, 3]
    pending = list(range(len(child)))
    while pending:
        j = next(j for j in pending if R[parent[j]] is not None)
        pending.remove(j)
        a = torch.as_tensor(axis[j] / np.linalg.norm(axis[j]), dtype=dt).expand(B, 3)
        v = values[:, j]
        turn = v if JOINT_TYPES[kind[j]] in ("revolute", "continuous") else torch.zeros_like(v)
        slide = v if JOINT_TYPES[kind[j]] == "prismatic" else torch.zeros_like(v)
        o_R = torch.as_tensor(origin[j][:3, :3], dtype=dt).expand(B, 3, 3)
        o_t = torch.as_tensor(origin[j][:3, 3], dtype=dt)
        R_local = o_R @ axis_angle_to_matrix(a, turn)
        t_local = (o_R @ (a * slide[:, None])[..., None])[..., 0] + o_t
        R[child[j]] = R[parent[j]] @ R_local
        t[child[j]] = (R[parent[j]] @ t_local[..., None])[..., 0] + t[parent[j]]
    return torch.stack(R, dim=1), torch.stack(t, dim=1)


def _inputs(hand, dtype, batch: int, seed: int):
    q = torch.as_tensor(hand.random_q(batch, seed=seed), dtype=dtype)
    pose = torch.randn(batch, 7, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    return q, pose_to_matrix(pose).to(dtype)


def _movable_values(hand, q, joint_names):
    """(B, J) values of the named joints from q, through HandModel's mimic map; 0 for fixed."""
    full = hand.full_q(q)
    cols = [full[:, hand.movable_joint_names.index(n)] if n in hand.movable_joint_names
            else torch.zeros_like(full[:, 0]) for n in joint_names]
    return torch.stack(cols, dim=1)


@pytest.fixture(scope="module")
def urdf_joints():
    """name -> yourdfpy joints of each hand's URDF, read independently of HandModel."""
    out = {}
    for name in ALL_HANDS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robot = yourdfpy.URDF.load(str(load_hand(name).urdf_path), load_meshes=False,
                                       build_scene_graph=False)
        out[name] = {j.name: j for j in robot.robot.joints}
    return out


@pytest.mark.parametrize("dtype", DTYPES, ids=str)
@pytest.mark.parametrize("name", ALL_HANDS)
def test_hand_model_fk_is_the_reference_bit_for_bit(name, dtype, urdf_joints):
    hand = load_hand(name)
    joints = [urdf_joints[name][n] for n in hand.joint_names_all]
    link = {n: i for i, n in enumerate(hand.link_names)}
    for batch, seed in ((1, 0), (7, 1)):
        q, root_T = _inputs(hand, dtype, batch, seed)
        R, t = _reference_frames(
            parent=[link[j.parent] for j in joints], child=[link[j.child] for j in joints],
            origin=[np.eye(4) if j.origin is None else j.origin for j in joints],
            axis=[np.array([1.0, 0, 0]) if j.axis is None else np.asarray(j.axis, float) for j in joints],
            kind=[JOINT_TYPES.index(j.type) for j in joints],
            values=_movable_values(hand, q, hand.joint_names_all), root_T=root_T)
        T = hand.forward_kinematics(q, root_T)
        assert T.dtype == dtype
        assert torch.equal(T[..., :3, :3], R) and torch.equal(T[..., :3, 3], t)
        assert torch.equal(hand.node_frames(q, root_T), T[:, torch.as_tensor(hand.graph.node_link_index)])


@pytest.mark.parametrize("dtype", DTYPES, ids=str)
@pytest.mark.parametrize("name", ALL_HANDS)
def test_hand_graph_fk_is_the_reference_bit_for_bit(name, dtype):
    hand = load_hand(name)
    g = hand.graph
    hg = HandGraph.from_hand(hand, 10.0, dtype=dtype)
    for batch, seed in ((1, 2), (7, 3)):
        q, root_T = _inputs(hand, dtype, batch, seed)
        R, t = _reference_frames(
            parent=g.edge_index[0], child=g.edge_index[1], origin=g.edge_origin, axis=g.edge_axis,
            kind=g.edge_type, values=_movable_values(hand, q, g.edge_joint), root_T=root_T)
        R_hg, t_hg = hg.forward_kinematics(q, root_T)
        assert R_hg.dtype == dtype
        assert torch.equal(R_hg, R) and torch.equal(t_hg, t)


def test_chain_moves_to_dtype_and_keeps_indices():
    chain = load_hand("barrett").chain
    moved = chain.to(torch.float32)
    assert moved.origin.dtype == moved.axis.dtype == moved.mimic.dtype == torch.float32
    assert moved.movable.dtype == moved.frame_slot.dtype == moved.levels[0][0].dtype == torch.long
    assert torch.equal(moved.origin, chain.origin.float())
    assert chain.origin.dtype == torch.float64  # the original is left as it was
