"""HandModel: FK against yourdfpy, graph structure, mimic, normalisation, gradients."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
import yourdfpy

from ggn_bench.hands import hand_names, load_hand

ALL_HANDS = hand_names("all")


def _yourdfpy_frames(hand, q: np.ndarray) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = yourdfpy.URDF.load(str(hand.urdf_path), load_meshes=False, build_scene_graph=True)
    assert list(robot.actuated_joint_names) == list(hand.actuated_joint_names)
    out = np.zeros((len(q), len(hand.link_names), 4, 4))
    for b, qb in enumerate(q):
        robot.update_cfg(qb)
        for i, link in enumerate(hand.link_names):
            out[b, i] = robot.get_transform(link, hand.root_link)
    return out


def test_eleven_hands_registered():
    assert len(ALL_HANDS) == 11
    assert set(hand_names("base")) == {"allegro", "barrett", "leap", "shadow"}
    assert set(hand_names("ablations")) == {
        "allegro_wo_f1", "allegro_wo_f2", "allegro_wo_f3",
        "shadow_wo_f1", "shadow_wo_f2", "shadow_wo_f3", "shadow_wo_f4",
    }


@pytest.mark.parametrize("name", ALL_HANDS)
def test_fk_matches_yourdfpy(name):
    hand = load_hand(name)
    q = hand.random_q(100, seed=1)
    ours = hand.forward_kinematics(torch.as_tensor(q, dtype=torch.float64)).numpy()
    ref = _yourdfpy_frames(hand, q)
    np.testing.assert_allclose(ours, ref, atol=1e-6)


@pytest.mark.parametrize("name", ["allegro", "barrett", "shadow"])
def test_fk_float32_close_to_float64(name):
    hand = load_hand(name)
    q = torch.as_tensor(hand.random_q(32, seed=2))
    f64 = hand.forward_kinematics(q.double())
    f32 = hand.forward_kinematics(q.float())
    assert f32.dtype == torch.float32
    np.testing.assert_allclose(f32.numpy(), f64.numpy(), atol=2e-6)


def test_root_pose_moves_everything_rigidly():
    hand = load_hand("allegro")
    q = torch.as_tensor(hand.random_q(4, seed=3))
    pose = torch.tensor([[0.1, -0.2, 0.3, 0.5, 0.5, -0.5, 0.5]], dtype=torch.float64).expand(4, 7)
    local = hand.forward_kinematics(q)
    world = hand.forward_kinematics(q, pose)
    from ggn_bench.geometry import pose_to_matrix

    T = pose_to_matrix(pose)
    np.testing.assert_allclose(world.numpy(), (T[:, None] @ local).numpy(), atol=1e-12)


def test_barrett_mimic_couples_joints():
    hand = load_hand("barrett")
    assert hand.dof == 4
    assert set(hand.actuated_joint_names) == {"bh_j11_joint", "bh_j12_joint", "bh_j22_joint", "bh_j32_joint"}
    q = torch.as_tensor(hand.random_q(5, seed=4))
    full = hand.full_q(q)
    mov = list(hand.movable_joint_names)
    act = list(hand.actuated_joint_names)
    np.testing.assert_allclose(full[:, mov.index("bh_j33_joint")], 0.344262295082 * q[:, act.index("bh_j32_joint")])
    np.testing.assert_allclose(full[:, mov.index("bh_j21_joint")], q[:, act.index("bh_j11_joint")])


@pytest.mark.parametrize("name,dof,fingers",
                         [("allegro", 16, 4), ("shadow", 22, 5), ("barrett", 4, 3), ("leap", 16, 4)])
def test_graph_structure(name, dof, fingers):
    hand = load_hand(name)
    g = hand.graph
    assert hand.dof == dof
    assert g.num_edges == g.num_nodes - 1  # a tree
    assert g.node_names[g.palm_hub] == hand.root_link
    assert g.node_points.shape == (g.num_nodes, 64, 3)
    assert np.isfinite(g.node_points).all()
    # every actuated joint's child link is a node, exactly once
    acts = sorted(i for i in g.node_actuated_index if i >= 0)
    assert acts == list(range(dof))
    assert int(g.node_is_fingertip.sum()) == fingers
    # depth is consistent with edges
    for p, c in g.edge_index.T:
        assert g.node_depth[c] == g.node_depth[p] + 1


def test_surface_points_follow_links():
    hand = load_hand("allegro")
    q = torch.as_tensor(hand.random_q(3, seed=5))
    pts = hand.surface_points(q)
    frames = hand.node_frames(q)
    assert pts.shape == (3, hand.graph.num_nodes, 64, 3)
    # points stay at fixed distance from their link origin under any q (rigid links)
    d_local = np.linalg.norm(hand.graph.node_points, axis=-1)
    d_world = (pts - frames[..., None, :3, 3]).norm(dim=-1).numpy()
    np.testing.assert_allclose(d_world, np.broadcast_to(d_local, d_world.shape), atol=1e-6)


def test_normalisation_round_trip_and_range():
    hand = load_hand("shadow")
    q = torch.as_tensor(hand.random_q(50, seed=6))
    qn = hand.normalize_q(q)
    assert qn.min() >= -1 and qn.max() <= 1
    torch.testing.assert_close(hand.denormalize_q(qn), q)
    lo = torch.as_tensor(hand.lower)[None]
    hi = torch.as_tensor(hand.upper)[None]
    torch.testing.assert_close(hand.normalize_q(lo), -torch.ones_like(lo))
    torch.testing.assert_close(hand.normalize_q(hi), torch.ones_like(hi))


def test_fk_is_differentiable():
    hand = load_hand("allegro")
    q = torch.as_tensor(hand.random_q(1, seed=7)).requires_grad_(True)
    tips = hand.fingertips(q)
    tips.sum().backward()
    grad = q.grad.clone()
    eps = 1e-6
    num = torch.zeros_like(grad)
    with torch.no_grad():
        for i in range(hand.dof):
            dq = torch.zeros_like(q)
            dq[0, i] = eps
            num[0, i] = (hand.fingertips(q + dq).sum() - hand.fingertips(q - dq).sum()) / (2 * eps)
    torch.testing.assert_close(grad, num, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("name", ["allegro", "barrett", "shadow", "leap"])
def test_palm_frame_faces_where_fingers_close(name):
    """The spec's palm normal (+z) points to where the fingertips go when the hand closes."""
    hand = load_hand(name)
    open_q = torch.as_tensor(hand.open_q)[None]
    closed = torch.as_tensor(0.5 * (hand.lower + hand.upper))[None]
    palm = torch.as_tensor(hand.spec.palm_transform)
    def in_palm(q):
        tips = hand.fingertips(q)[0]
        return (tips - palm[:3, 3]) @ palm[:3, :3]
    dz = in_palm(closed)[:, 2] - in_palm(open_q)[:, 2]
    # non-thumb fingers move towards +z of the palm frame when flexing
    assert (dz[:-1] > 0).all() if name != "barrett" else (dz > 0).all(), dz


def test_ablated_hand_keeps_remaining_fk():
    base = load_hand("allegro")
    abl = load_hand("allegro_wo_f2")
    assert abl.dof == base.dof - 4
    assert len(abl.link_names) == len(base.link_names) - 5
    assert "link_4.0" not in abl.link_names
    q_abl = torch.as_tensor(abl.random_q(20, seed=8))
    # the same joint values on the base hand (removed finger at anything) give the same frames
    q_base = torch.zeros(20, base.dof, dtype=torch.float64)
    for i, n in enumerate(abl.actuated_joint_names):
        q_base[:, base.actuated_joint_names.index(n)] = q_abl[:, i]
    fa = abl.forward_kinematics(q_abl)
    fb = base.forward_kinematics(q_base)
    for i, link in enumerate(abl.link_names):
        torch.testing.assert_close(fa[:, i], fb[:, base.link_names.index(link)], atol=1e-12, rtol=0)


def test_content_hash_is_kept_until_the_urdf_changes(tmp_path):
    import dataclasses
    import os
    import shutil

    spec = load_hand("allegro").spec
    urdf = tmp_path / "allegro.urdf"
    shutil.copy(spec.urdf, urdf)
    copy = dataclasses.replace(spec, urdf=urdf)
    first = copy.content_hash()
    assert copy.content_hash() == first == dataclasses.replace(spec, urdf=urdf).content_hash()
    urdf.write_text(urdf.read_text() + "<!-- edited -->\n")
    os.utime(urdf, ns=(1, 1))  # even with an mtime from the past, the size differs
    assert copy.content_hash() != first
    assert dataclasses.replace(copy, palm_xyz=(0.0, 0.0, 0.01)).content_hash() != copy.content_hash()
