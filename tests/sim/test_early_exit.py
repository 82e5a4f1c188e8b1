"""The exact early exit (sim/early_exit.py): its geometry, its closed form, and trials that end with
the outcome the full simulation gives. Steps are counted, not timed."""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import trimesh

from ggn_bench.contact.penetration import part_planes
from ggn_bench.generators.heuristic import close_until_contact
from ggn_bench.hands import load_hand
from ggn_bench.sim.early_exit import (
    ExitRule,
    ReachSpheres,
    force_schedule,
    free_path,
    reach_spheres,
)
from ggn_bench.sim.hand_physics import physics_urdf
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.sapien_eval import GraspEvaluator, hand_articulation_builder, new_scene
from tests.sim.test_sim import rolled, side_palm

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import sapien


def _robot(name: str):
    p = Protocol()
    scene = new_scene(p)
    return scene, hand_articulation_builder(scene, str(physics_urdf(load_hand(name), p)), p).build()


@pytest.mark.parametrize("name", ["allegro", "barrett", "shadow", "leap"])
def test_reach_spheres_hold_every_shape_in_random_configurations(name):
    """Every vertex of every collision shape, in 30 random configurations within the limits, lies
    inside one of the spheres (the bound is what the exit's soundness rests on)."""
    from ggn_bench.sim.early_exit import shape_reach

    scene, robot = _robot(name)
    spheres = reach_spheres(robot)
    root_inv = np.linalg.inv(robot.get_root().entity_pose.to_transformation_matrix())
    limits = robot.get_qlimits()
    rng = np.random.default_rng(0)
    for _ in range(30):
        lo, hi = limits[:, 0], limits[:, 1]
        robot.set_qpos((lo + rng.random(len(lo)) * (hi - lo)).astype(np.float32))
        for link in robot.get_links():
            T = root_inv @ link.entity_pose.to_transformation_matrix()
            for shape in link.get_collision_shapes():
                centre, radius = shape_reach(shape)
                world_centre = T[:3, :3] @ centre + T[:3, 3]
                # the shape's own bounding sphere must lie in one reach sphere
                inside = np.linalg.norm(spheres.centres - world_centre, axis=1) + radius <= spheres.radii + 1e-6
                assert inside.any(), f"{name}/{link.name}: a shape leaves every reach sphere"
    assert spheres.contact_offset == pytest.approx(Protocol().contact_offset)


def test_free_path_is_physx_s_integration():
    """A free box with spin, pushed as the protocol pushes: its centre of mass follows the closed
    form to well within the margin the exit leaves (measured 2e-5 m after 1,400 steps)."""
    p = Protocol()
    scene = new_scene(p)
    box = trimesh.creation.box([0.05, 0.08, 0.03])
    box.apply_translation([0.01, 0.0, 0.005])
    body = sapien.physx.PhysxRigidDynamicComponent()
    material = sapien.physx.PhysxMaterial(p.friction, p.friction, p.restitution)
    shape = sapien.physx.PhysxCollisionShapeConvexMesh(vertices=np.asarray(box.vertices, np.float32),
                                                       scale=np.ones(3, np.float32), material=material)
    shape.set_density(p.density)
    body.attach(shape)
    entity = sapien.Entity()
    entity.add_component(body)
    scene.add_entity(entity)
    body.set_linear_velocity(np.array([0.3, -0.2, 0.1], np.float32))
    body.set_angular_velocity(np.array([1.0, 2.0, -0.5], np.float32))
    c = np.asarray(body.cmass_local_pose.p, float)

    def com():
        T = entity.pose.to_transformation_matrix()
        return T[:3, :3] @ c + T[:3, 3]

    schedule = force_schedule(p)
    x0, v0 = com(), np.asarray(body.linear_velocity, float)
    seen = []
    for a in schedule:
        body.add_force_torque((a * body.mass).astype(np.float32), np.zeros(3, np.float32))
        scene.step()
        seen.append(com())
    xs, _ = free_path(x0, v0, schedule, p.dt / p.substeps)
    assert np.abs(np.array(seen) - xs).max() < 2e-4


def test_a_rule_never_decides_while_the_object_is_in_reach_or_might_end_within_the_threshold():
    p = Protocol()
    spheres = ReachSpheres(np.zeros((1, 3)), np.array([0.1]), 0.01)
    rule = ExitRule(p, spheres, np.eye(4), object_radius=0.02, object_offset=0.01, com_local=np.zeros(3),
                    sleep_threshold=0.005)
    after_squeeze = np.array([0.2, 0.0, 0.0])
    squeeze_end = p.squeeze_steps * p.substeps
    # in reach now
    assert rule.check(squeeze_end, np.array([0.12, 0.0, 0.0]), np.zeros(3), np.eye(3), np.zeros(3),
                      after_squeeze) is None
    # out of reach and at rest: the pushes carry it 1.5 m on each axis, so it fails for certain
    rule.next_full = 0
    d = rule.check(squeeze_end, after_squeeze, np.zeros(3), np.eye(3), np.zeros(3), after_squeeze)
    assert d is not None and d.final_displacement_lower_m > p.threshold_m
    # a path that crosses the hand's reach later: no decision
    rule.next_full = 0
    toward = np.array([-2.0, 0.0, 0.0])
    assert rule.check(squeeze_end, after_squeeze, toward, np.eye(3), np.zeros(3), after_squeeze) is None
    # too slow to be safe from sleep in the squeeze: no decision there
    rule.next_full = 0
    assert rule.check(10, after_squeeze, np.array([0.01, 0, 0]), np.eye(3), np.zeros(3), None) is None


def _cylinder_trials(protocol: Protocol, name: str = "allegro"):
    radius, gap, roll = 0.03, 0.002, np.pi / 2
    mesh = trimesh.creation.cylinder(radius=radius, height=0.12, sections=32)
    obj = SimpleNamespace(name="cylinder", mesh=mesh, convex_parts=[mesh])
    hand = load_hand(name)
    held = rolled(side_palm(radius + gap), roll)
    q_held = close_until_contact(hand, part_planes(obj.convex_parts), held[None])[0]
    behind = np.diag([-1.0, -1.0, 1.0, 1.0]) @ side_palm(0.6)  # at -x, where the pushes never carry the object
    palms = np.stack([held, side_palm(0.2 + radius), behind])  # held; touches nothing; far away
    qs = np.stack([q_held, hand.open_q, hand.open_q])
    roots = hand.root_pose_from_palm(torch.as_tensor(palms)).numpy()
    return GraspEvaluator(hand, obj, protocol).run(qs, roots)


def test_stopped_trials_fail_as_in_full_and_a_held_grasp_runs_every_step():
    full = _cylinder_trials(Protocol(early_exit=False))
    fast = _cylinder_trials(Protocol())
    assert [r.success for r in full] == [r.success for r in fast] == [True, False, False]
    assert fast[0] == full[0].__class__(**{**full[0].__dict__, "sim_seconds": fast[0].sim_seconds})  # to the bit
    assert fast[0].stopped_at_step is None
    all_steps = (Protocol().squeeze_steps + 6 * Protocol().push_steps) * Protocol().substeps
    for f, e in zip(full[1:], fast[1:]):
        assert e.stopped_at_step is not None and e.stopped_at_step < all_steps and f.stopped_at_step is None
        # a centred cylinder: centre of mass and origin coincide, so the closed form is exact
        assert e.final_displacement_m == pytest.approx(f.final_displacement_m, abs=1e-3)
        assert e.contact_links == f.contact_links == 0
    # out of reach from the start, but at rest in the squeeze (it could fall asleep there): stopped
    # at the first check of the pushes
    assert fast[2].stopped_at_step == Protocol().squeeze_steps * Protocol().substeps + 20


def test_the_exit_is_in_the_protocol_hash_and_old_runs_keep_theirs():
    assert Protocol().hash != Protocol(early_exit=False).hash
    old = {k: v for k, v in Protocol(early_exit=False).to_dict().items() if k != "early_exit"}
    assert Protocol.from_dict(old).hash == Protocol(early_exit=False).hash
    assert Protocol.from_dict(old).early_exit is False


def test_synthesis_config_identity_ignores_the_exit():
    """The exit only ends failures, and synthesis stores successes: sets made with and without it
    are one set (the v3 set was begun without it)."""
    import dataclasses
    import json

    from ggn_bench.data.runner import config_identity
    from ggn_bench.data.synth import fast_recipe

    on = fast_recipe()
    off = dataclasses.replace(on, protocol=Protocol(early_exit=False))
    legacy = json.loads(json.dumps(off.to_dict()))
    legacy["protocol"].pop("early_exit")
    assert config_identity(on.to_dict()) == config_identity(off.to_dict()) == config_identity(legacy)


@pytest.mark.slow
def test_a_fixed_set_of_method_grasps_ends_as_in_full():
    """Heuristic and random grasps on two proc40 shapes (one with its centre of mass off its
    origin): every outcome the same with the exit, some trials stopped, and each stopped trial's
    closed-form displacement within 2|c| (plus the float margin) of the simulated one."""
    from ggn_bench.objects import load_object
    from ggn_bench.sim.early_exit import FLOAT_MARGIN_M, FLOAT_MARGIN_RELATIVE
    from scripts.early_exit_bench import pair_trials

    stopped = 0
    for method in ("heuristic", "random"):
        for obj_name in ("proc40/cube_medium", "proc40/mug"):
            obj = load_object(obj_name)
            vols = np.array([p.volume for p in obj.convex_parts])
            c = np.linalg.norm((vols[:, None] * np.array([p.center_mass for p in obj.convex_parts])).sum(0)
                               / vols.sum())
            rows = pair_trials(method, "allegro", obj_name, 6, 0)[1:]
            assert [r["success_full"] for r in rows] == [r["success_exit"] for r in rows]
            for r in rows:
                if r["stopped_at_step"] is not None:
                    stopped += 1
                    bound = 2 * c + FLOAT_MARGIN_M + FLOAT_MARGIN_RELATIVE * r["final_full"]
                    assert abs(r["final_exit"] - r["final_full"]) <= bound
                    assert not r["success_full"]
    assert stopped >= 4
