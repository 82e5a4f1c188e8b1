"""The loading policies of the protocol, each on a small hand this test writes: an effort of 0,
a link inertia no rigid body has, and a mesh collision (one convex hull, as in Isaac Gym)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from ggn_bench.errors import HandError
from ggn_bench.hands.model import HandModel
from ggn_bench.hands.spec import load_spec
from ggn_bench.sim.hand_physics import drive_force_limits, inertia_problems, physics_urdf
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.sapien_eval import GraspEvaluator, hand_articulation_builder, new_scene

BOX = '<collision><origin xyz="0 0 0.02"/><geometry><box size="0.02 0.02 0.04"/></geometry></collision>'
LIMIT = '<limit lower="0" upper="1.5" effort="{effort}" velocity="1"/>'


def toy_hand(tmp_path: Path, *, effort: str = "1", a1_inertial: str = "", a1_collision: str = BOX) -> HandModel:
    """A palm with two 2-link fingers (the shape of the hands-CLI toy), written to ``tmp_path``."""
    lim = LIMIT.format(effort=effort)
    urdf = f"""<?xml version="1.0"?>
<robot name="toy">
  <link name="palm"><collision><geometry><box size="0.08 0.08 0.02"/></geometry></collision></link>
  <link name="a1">{a1_inertial}{a1_collision}</link>
  <link name="a2">{BOX}</link>
  <link name="b1">{BOX}</link>
  <link name="b2">{BOX}</link>
  <joint name="ja1" type="revolute"><parent link="palm"/><child link="a1"/><origin xyz="0.03 0 0.01"/><axis xyz="0 1 0"/>{lim}</joint>
  <joint name="ja2" type="revolute"><parent link="a1"/><child link="a2"/><origin xyz="0 0 0.04"/><axis xyz="0 1 0"/>{lim}</joint>
  <joint name="jb1" type="revolute"><parent link="palm"/><child link="b1"/><origin xyz="-0.03 0 0.01"/><axis xyz="0 -1 0"/>{lim}</joint>
  <joint name="jb2" type="revolute"><parent link="b1"/><child link="b2"/><origin xyz="0 0 0.04"/><axis xyz="0 -1 0"/>{lim}</joint>
</robot>
"""  # noqa: E501
    (tmp_path / "hand.urdf").write_text(urdf)
    (tmp_path / "spec.yaml").write_text(
        "name: toy\nurdf: hand.urdf\nfingers:\n"
        "  - {id: F1, name: a, root_joint: ja1, tip_link: a2}\n"
        "  - {id: F2, name: b, root_joint: jb1, tip_link: b2}\n")
    return HandModel(load_spec(tmp_path / "spec.yaml"))


def articulation(hand: HandModel, protocol: Protocol):
    scene = new_scene(protocol)
    robot = hand_articulation_builder(scene, physics_urdf(hand, protocol), protocol).set_scene(scene).build()
    return scene, robot


def drive_to(hand: HandModel, protocol: Protocol, target: float, steps: int = 200) -> np.ndarray:
    """Joint positions after driving every joint towards ``target`` with the protocol's drives."""
    scene, robot = articulation(hand, protocol)
    limits = drive_force_limits(hand, protocol)
    for j in robot.get_active_joints():
        j.set_drive_property(protocol.stiffness, protocol.damping, limits[j.name], "force")
        j.set_drive_target(target)
    for _ in range(steps):
        scene.step()
    return np.asarray(robot.get_qpos())


# ---- effort 0 -------------------------------------------------------------------------------------------
def test_a_zero_effort_gets_the_protocols_force_limit_and_the_finger_closes(tmp_path):
    hand = toy_hand(tmp_path, effort="0")
    assert set(drive_force_limits(hand, Protocol()).values()) == {10.0}
    assert set(drive_force_limits(hand, Protocol(zero_effort_nm=None)).values()) == {0.0}
    closed = drive_to(hand, Protocol(), 1.0)
    still = drive_to(hand, Protocol(zero_effort_nm=None), 1.0)
    assert (closed > 0.9).all(), closed  # drives with force reach the target
    assert (np.abs(still) < 0.01).all(), still  # PhysX takes a 0 limit literally: no force


def test_a_written_effort_is_kept_and_drive_force_limit_overrides_all(tmp_path):
    hand = toy_hand(tmp_path, effort="2.5")
    assert set(drive_force_limits(hand, Protocol()).values()) == {2.5}
    assert set(drive_force_limits(hand, Protocol(drive_force_limit=7.0)).values()) == {7.0}


# ---- an inertia no rigid body has ---------------------------------------------------------------------------
BAD_INERTIAL = ('<inertial><mass value="0.05"/>'
                '<inertia ixx="0" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>')
TRIANGLE_INERTIAL = ('<inertial><mass value="0.05"/>'
                     '<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-5"/></inertial>')


@pytest.mark.parametrize("inertial,why", [(BAD_INERTIAL, "not positive definite"),
                                          (TRIANGLE_INERTIAL, "violate the triangle inequality")])
def test_invalid_inertias_are_found(tmp_path, inertial, why):
    hand = toy_hand(tmp_path, a1_inertial=inertial)
    problems = inertia_problems(hand.urdf_path)
    assert [p.link for p in problems] == ["a1"] and why in problems[0].why


def test_an_invalid_inertia_is_computed_from_the_links_shapes_by_default(tmp_path):
    hand = toy_hand(tmp_path, a1_inertial=BAD_INERTIAL)
    _, robot = articulation(hand, Protocol())
    a1 = next(link for link in robot.get_links() if link.name == "a1")
    assert a1.mass == pytest.approx(0.02 * 0.02 * 0.04 * 1000.0, rel=1e-3)  # the box at 1000 kg/m^3
    assert (np.asarray(a1.inertia) > 0).all()


def test_an_invalid_inertia_under_the_error_policy_names_the_hand_and_link(tmp_path):
    hand = toy_hand(tmp_path, a1_inertial=BAD_INERTIAL)
    with pytest.raises(HandError, match=r"hand 'toy', link 'a1': inertia not positive definite") as exc:
        physics_urdf(hand, Protocol(invalid_inertia="error"))
    assert str(hand.urdf_path) in str(exc.value)


def test_an_invalid_inertia_sent_as_written_is_a_recorded_failure_not_a_crash(tmp_path):
    """The behaviour of runs made before the policy: SAPIEN asserts; each trial records why."""
    hand = toy_hand(tmp_path, a1_inertial=BAD_INERTIAL)
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    obj = SimpleNamespace(name="box", convex_parts=[box])
    root = np.eye(4)[None].repeat(2, axis=0)
    root[:, 2, 3] = 0.5
    results = GraspEvaluator(hand, obj, Protocol(invalid_inertia="urdf")).run(np.zeros((2, hand.dof)), root)
    assert all(not r.success for r in results)
    assert all("hand 'toy'" in r.failure and "invalid moment of inertia" in r.failure for r in results)
    assert all("links whose inertia no rigid body has: a1" in r.failure for r in results)


# ---- a mesh collision is one convex hull -------------------------------------------------------------------
def test_a_mesh_collision_becomes_its_convex_hull(tmp_path):
    """An L-shaped (non-convex) mesh: the link collides as its hull, and its mass (no inertial:
    computed from the shape at link_density) is the hull's volume, not the mesh's."""
    ell = trimesh.boolean.union([trimesh.creation.box((0.02, 0.02, 0.04)).apply_translation((0, 0, 0.02)),
                                 trimesh.creation.box((0.03, 0.02, 0.01)).apply_translation((0.025, 0, 0.035))])
    ell.export(tmp_path / "ell.obj")
    hand = toy_hand(tmp_path, a1_collision='<collision><geometry><mesh filename="ell.obj"/></geometry></collision>')
    _, robot = articulation(hand, Protocol())
    a1 = next(link for link in robot.get_links() if link.name == "a1")
    shapes = a1.get_collision_shapes()
    assert len(shapes) == 1 and type(shapes[0]).__name__ == "PhysxCollisionShapeConvexMesh"
    hull = ell.convex_hull
    assert hull.volume > ell.volume * 1.2  # the mesh really is not convex
    assert a1.mass == pytest.approx(hull.volume * 1000.0, rel=1e-3)
    np.testing.assert_allclose(np.sort(np.asarray(shapes[0].vertices), axis=0),
                               np.sort(np.asarray(hull.vertices, dtype=np.float32), axis=0), atol=1e-6)


def test_a_hand_the_simulator_refuses_fails_its_trials_and_the_run_goes_on(tmp_path, monkeypatch):
    """A run never ends on a simulator assertion: the refused hand's trials record why."""
    from ggn_bench.bench.run import RunConfig, run_benchmark
    from ggn_bench.hands import registry
    from ggn_bench.store import read_chunks

    monkeypatch.setenv("GGN_BENCH_HANDS", str(tmp_path / "user-hands"))
    registry._load_hand_cached.cache_clear()
    toy_hand(tmp_path, a1_inertial=BAD_INERTIAL)
    registry.register_user_hand("toyinertia", tmp_path / "hand.urdf", tmp_path / "spec.yaml")
    mesh = tmp_path / "box.stl"
    trimesh.creation.box((0.05, 0.05, 0.05)).export(mesh)
    s = run_benchmark(RunConfig(method="tests.plugins:FarGenerator", hands=("toyinertia", "allegro"),
                                objects=(str(mesh),), grasps=2, out=tmp_path / "r",
                                protocol=Protocol(invalid_inertia="urdf")))
    rows = read_chunks(s.run_dir)
    refused = rows[rows["hand"] == "toyinertia"]["failure"]
    assert s.pairs_written == 2 and len(refused) == 2
    assert refused.str.contains("SAPIEN refused its URDF: invalid moment of inertia").all()
    assert refused.str.contains("a1").all()
    assert rows[rows["hand"] == "allegro"]["failure"].isna().all()  # the other hand ran
    registry._load_hand_cached.cache_clear()


# ---- the palm held by DRO-Grasp's virtual joints -----------------------------------------------------------
def test_virtual_joints_put_the_root_at_the_grasp_pose_and_hold_it(tmp_path):
    from scipy.spatial.transform import Rotation

    from ggn_bench.sim.hand_physics import virtual_joint_values

    hand = toy_hand(tmp_path)
    protocol = Protocol(root="virtual_joints", self_collision=False)
    root_T = np.eye(4)
    root_T[:3, :3] = Rotation.from_euler("xyz", [0.7, -0.4, 2.5]).as_matrix()
    root_T[:3, 3] = [0.05, -0.12, 0.3]
    scene, robot = articulation(hand, protocol)
    held = virtual_joint_values(root_T)
    limits = drive_force_limits(hand, protocol)
    joints = robot.get_active_joints()
    assert [j.name for j in joints[:6]] == list(held)
    for j in joints:
        j.set_drive_property(protocol.stiffness, protocol.damping, limits[j.name], "force")
        j.set_drive_target(held.get(j.name, 0.0))
    robot.set_qpos(np.array([held.get(j.name, 0.0) for j in joints], dtype=np.float32))
    palm = next(link for link in robot.get_links() if link.name == hand.root_link)
    np.testing.assert_allclose(palm.entity_pose.to_transformation_matrix(), root_T, atol=1e-5)
    for _ in range(100):
        scene.step()
    np.testing.assert_allclose(palm.entity_pose.to_transformation_matrix(), root_T, atol=1e-4)  # held
