"""Every registered hand builds in SAPIEN as a fixed-root articulation that holds still."""

from __future__ import annotations

import numpy as np
import pytest

from ggn_bench.hands import hand_names, load_hand
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.sapien_eval import build_hand_articulation, new_scene, physics_urdf


@pytest.mark.parametrize("name", hand_names("all"))
def test_builds_as_fixed_root_articulation(name):
    hand = load_hand(name)
    protocol = Protocol(self_collision=False)
    scene = new_scene(protocol)
    robot = build_hand_articulation(scene, physics_urdf(hand), protocol)
    joints = {j.name for j in robot.get_active_joints()}
    assert joints == set(hand.movable_joint_names)
    assert {lk.name for lk in robot.get_links()} == set(hand.link_names)
    root = robot.get_links()[0]
    assert root.name == hand.root_link
    q = hand.full_q(__import__("torch").as_tensor(0.5 * (hand.lower + hand.upper))[None]).numpy()[0]
    by_name = dict(zip(hand.movable_joint_names, q))
    for j in robot.get_active_joints():
        j.set_drive_property(protocol.stiffness, protocol.damping, 100.0, "force")
        j.set_drive_target(float(by_name[j.name]))
    robot.set_qpos(np.array([by_name[j.name] for j in robot.get_active_joints()], dtype=np.float32))
    before = np.array(root.entity.pose.p)
    for _ in range(50):
        scene.step()
    assert np.allclose(np.array(root.entity.pose.p), before, atol=1e-6)  # fixed root
    held = np.array([by_name[j.name] for j in robot.get_active_joints()])
    assert np.abs(robot.get_qpos() - held).max() < 0.05  # drives hold the configuration
