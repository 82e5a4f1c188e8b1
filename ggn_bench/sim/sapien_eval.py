"""The perturbation test in SAPIEN 3 on the CPU.

One fresh PhysX scene per trial, so a trial's outcome depends only on its grasp (never on
the trials before it): results are identical across runs, chunk orders and worker counts.
The parsed hand (a physics-only URDF copy, since parsing visuals needs a render device) is
reused across trials, so a trial's scene costs a few milliseconds, not the 20 ms of a parse.

Facts of SAPIEN 3.0.x this relies on: ``get_active_joints()`` is not in URDF order (joints are
mapped by name); forces from ``add_force_torque`` are cleared after every ``scene.step()``
(they are re-applied every substep); drive force limits are set explicitly; every movable
joint, mimic joints included, is driven to its own target (mimic targets from the linear
mimic map), so coupling does not depend on SAPIEN's tendon support.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import torch

from ggn_bench.contact.penetration import part_planes, penetration_depth
from ggn_bench.contact.squeeze import squeeze_targets
from ggn_bench.hands.model import HandModel
from ggn_bench.sim.early_exit import (
    CHECK_EVERY,
    ExitDecision,
    ExitRule,
    ReachSpheres,
    reach_spheres,
)
from ggn_bench.sim.hand_physics import (
    drive_force_limits,
    inertia_problems,
    physics_urdf,
    virtual_joint_values,
)
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.trial import SimObject, SimulatorError, TrialResult, failed_trial

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # "Failed to find system libvulkan": harmless on the CPU
    import sapien


GIVE_UP_CHECK = 20  # simulator steps between the distance checks of ``give_up_beyond_m``


def _configure(protocol: Protocol) -> None:
    px = sapien.physx
    px.set_scene_config(
        gravity=np.array([0.0, 0.0, -protocol.gravity], dtype=np.float32),
        enable_tgs=protocol.solver == "tgs",
        enable_enhanced_determinism=True,
        enable_pcm=True,
    )
    px.set_body_config(
        solver_position_iterations=protocol.position_iterations,
        solver_velocity_iterations=protocol.velocity_iterations,
    )
    px.set_shape_config(contact_offset=protocol.contact_offset, rest_offset=protocol.rest_offset)
    px.set_default_material(protocol.friction, protocol.friction, protocol.restitution)


def hand_articulation_builder(scene, urdf: str | Path, protocol: Protocol):
    """The parsed hand (physics only, fixed root) as a SAPIEN articulation builder.

    Parsing the URDF costs about 20 ms, ten times the rest of a scene; a builder can build
    into any later scene (``builder.set_scene(scene).build()``), so an evaluator parses once.
    """
    loader = scene.create_urdf_loader()
    loader.fix_root_link = True
    loader.set_material(protocol.friction, protocol.friction, protocol.restitution)
    loader.set_density(protocol.link_density)  # links without an inertial: from their shapes
    art_builders, _, _ = loader.parse(str(urdf))
    builder = art_builders[0]
    for lb in builder.link_builders:
        lb.visual_records = []
        if not protocol.self_collision:  # one shared group bit: links of the hand ignore each other
            lb.collision_groups[2] |= 1 << 30
    return builder


def build_hand_articulation(scene, urdf: str | Path, protocol: Protocol):
    """The hand as a fixed-root articulation (physics only) in ``scene``."""
    return hand_articulation_builder(scene, urdf, protocol).build()


def new_scene(protocol: Protocol):
    """A CPU PhysX scene configured by the protocol (no render system)."""
    _configure(protocol)
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    scene.set_timestep(protocol.dt / protocol.substeps)
    return scene


class GraspEvaluator:
    """Runs trials of one hand on one object under one protocol."""

    def __init__(self, hand: HandModel, obj: SimObject, protocol: Protocol | None = None) -> None:
        self.hand = hand
        self.obj = obj
        self.protocol = protocol or Protocol()
        self._urdf = str(physics_urdf(hand, self.protocol))
        self._parts = [np.asarray(p.vertices, dtype=np.float32) for p in obj.convex_parts]
        self._planes = part_planes(list(obj.convex_parts))
        self._efforts = drive_force_limits(hand, self.protocol)
        self._hand_builder = None  # parsed on the first trial, then reused for every scene
        self._reach: ReachSpheres | None = None  # of the first articulation built (root frame)

    # ---- scene -----------------------------------------------------------------------------
    def _build_scene(self, root_T: np.ndarray):
        p = self.protocol
        scene = new_scene(p)
        material = sapien.physx.PhysxMaterial(p.friction, p.friction, p.restitution)

        if self._hand_builder is None:
            try:
                self._hand_builder = hand_articulation_builder(scene, self._urdf, p)
            except (AssertionError, RuntimeError, ValueError) as exc:  # SAPIEN's loader asserts
                bad = inertia_problems(self.hand.urdf_tree)
                links = f" (links whose inertia no rigid body has: {', '.join(b.link for b in bad)})" if bad else ""
                raise SimulatorError(f"hand '{self.hand.name}' ({self.hand.urdf_path}): SAPIEN refused its URDF: "
                                     f"{exc or type(exc).__name__}{links}") from None
        robot = self._hand_builder.set_scene(scene).build()
        if p.root == "fixed":
            robot.set_root_pose(sapien.Pose(root_T.astype(np.float32)))

        entity = sapien.Entity()
        entity.name = "object"
        body = sapien.physx.PhysxRigidDynamicComponent()
        for verts in self._parts:
            shape = sapien.physx.PhysxCollisionShapeConvexMesh(
                vertices=verts, scale=np.ones(3, dtype=np.float32), material=material
            )
            shape.set_density(p.density)
            body.attach(shape)
        entity.add_component(body)
        entity.set_pose(sapien.Pose())
        scene.add_entity(entity)
        return scene, robot, body

    def _drive(self, robot, joint_values: dict[str, float], targets: dict[str, float]) -> None:
        p = self.protocol
        joints = robot.get_active_joints()
        qpos = np.zeros(len(joints), dtype=np.float32)
        for i, j in enumerate(joints):
            force = self._efforts[j.name]
            j.set_drive_property(p.stiffness, p.damping, force, "force")
            j.set_drive_target(float(targets[j.name]))
            j.set_drive_velocity_target(0.0)
            qpos[i] = joint_values[j.name]
        robot.set_qpos(qpos)
        robot.set_qvel(np.zeros_like(qpos))

    @staticmethod
    def _beyond(body, origin: np.ndarray, distance_m: float) -> bool:
        """The object is farther than ``distance_m`` from ``origin`` (a NaN pose is too)."""
        away = np.asarray(body.entity.pose.p, dtype=np.float64) - origin
        return not float(np.linalg.norm(away)) <= distance_m

    def _exit_rule(self, robot, body, root_T: np.ndarray) -> ExitRule | None:
        """The trial's exact early exit, or None where its argument does not hold (docs/reproducibility.md)."""
        p = self.protocol
        if not p.early_exit or p.root != "fixed" or p.gravity != 0.0 or float(body.linear_damping) != 0.0:
            return None
        if self._reach is None:
            self._reach = reach_spheres(robot)
        com_local = np.asarray(body.cmass_local_pose.p, dtype=np.float64)
        radius = max(float(np.linalg.norm(v.astype(np.float64) - com_local, axis=1).max()) for v in self._parts)
        offset = max(float(s.contact_offset) for s in body.get_collision_shapes())
        return ExitRule(p, self._reach, root_T, radius, offset, com_local, float(body.sleep_threshold))

    @staticmethod
    def _exit_check(rule: ExitRule, body, step: int, start: np.ndarray,
                    after_squeeze: np.ndarray | None) -> ExitDecision | None:
        pose = body.entity.pose
        if not rule.maybe_free(step, np.asarray(pose.p, dtype=np.float64)):
            return None
        T = np.asarray(pose.to_transformation_matrix(), dtype=np.float64)
        com = T[:3, :3] @ rule.com_local + T[:3, 3]
        return rule.check(step, com, np.asarray(body.linear_velocity, dtype=np.float64), T[:3, :3], start,
                          after_squeeze)

    def _contact_links(self, scene, body) -> int:
        links = set()
        for c in scene.get_contacts():
            bodies = c.bodies
            if body not in bodies:
                continue
            other = bodies[1] if bodies[0] is body else bodies[0]
            if any(pt.separation < 1e-3 for pt in c.points):
                links.add(other.entity.name)
        return len(links)

    # ---- trials ----------------------------------------------------------------------------
    def penetration_mm(self, q: np.ndarray, root_T: np.ndarray) -> np.ndarray:
        """Max depth (mm) of the hand's surface points inside the object, per grasp."""
        pts = self.hand.surface_points(torch.as_tensor(q, dtype=torch.float64),
                                       torch.as_tensor(root_T, dtype=torch.float64)).numpy()
        return penetration_depth(pts, self._planes).reshape(len(q), -1).max(axis=1) * 1000.0

    def run(self, q: np.ndarray, root_T: np.ndarray, give_up_beyond_m: float | None = None) -> list[TrialResult]:
        """Trials for grasps q (n, J) with root-link poses root_T (n, 4, 4) in the object frame.

        ``give_up_beyond_m`` (synthesis only, never the benchmark): end a trial as a failure once
        the object is that far from where the squeeze left it (or, during the squeeze, from
        where it started), checked every ``GIVE_UP_CHECK`` steps, or when no link touches it
        after the squeeze. Such a trial's row keeps the distance reached, not the final one.
        A lost object does not come back: of 230 successes (approach candidates, three hands, 8
        training objects) none moved more than 20.4 mm during the pushes, while 98.9 % of 730
        failures passed 10 cm, most within the first push; of 690 Shadow trials none of the 311
        objects that the squeeze carried beyond 10 cm, and none of the 460 that no link touched
        after it, held (``docs/data.md``)."""
        q = np.asarray(q, dtype=np.float64).reshape(-1, self.hand.dof)
        root_T = np.asarray(root_T, dtype=np.float64).reshape(-1, 4, 4)
        if not len(q):
            return []
        p = self.protocol
        outer, inner, _ = squeeze_targets(self.hand, q, root_T, p.outer_fraction, p.inner_fraction)
        full_outer = self.hand.full_q(torch.as_tensor(outer)).numpy()
        full_inner = self.hand.full_q(torch.as_tensor(inner)).numpy()
        pen = self.penetration_mm(q, root_T)
        results = []
        for i in range(len(q)):
            try:
                results.append(self._trial(q[i], root_T[i], full_outer[i], full_inner[i], pen[i], give_up_beyond_m))
            except SimulatorError as exc:
                results.append(failed_trial(str(exc)))
            except (AssertionError, RuntimeError) as exc:  # PhysX/SAPIEN refusing a scene
                results.append(failed_trial(f"hand '{self.hand.name}': the simulator refused the trial: "
                                            f"{type(exc).__name__}: {exc}"))
        return results

    def _trial(self, q, root_T, full_outer, full_inner, pen, give_up_beyond_m=None) -> TrialResult:
        """One grasp: squeeze, then the six pushes, in a fresh scene."""
        p = self.protocol
        names = self.hand.movable_joint_names
        t0 = time.perf_counter()
        scene, robot, body = self._build_scene(root_T)
        start_q, target_q = dict(zip(names, full_outer)), dict(zip(names, full_inner))
        if p.root == "virtual_joints":  # the palm is held at the grasp pose by its drives
            held = virtual_joint_values(root_T)
            start_q, target_q = {**start_q, **held}, {**target_q, **held}
        self._drive(robot, start_q, target_q)
        rule = self._exit_rule(robot, body, root_T)
        start = np.asarray(body.entity.pose.p, dtype=np.float64)
        gave_up, stop = False, None
        squeeze_n = p.squeeze_steps * p.substeps
        for step in range(squeeze_n):
            scene.step()
            if give_up_beyond_m is not None and step % GIVE_UP_CHECK == GIVE_UP_CHECK - 1:
                gave_up = self._beyond(body, start, give_up_beyond_m)  # thrown out by the closing fingers
                if gave_up:
                    break
            if rule is not None and (step + 1) % CHECK_EVERY == 0:
                stop = self._exit_check(rule, body, step + 1, start, None)
                if stop is not None:
                    break
        if stop is not None:
            return self._stopped(stop, pen, t0)
        after_squeeze = np.asarray(body.entity.pose.p, dtype=np.float64)
        contacts = self._contact_links(scene, body)
        if give_up_beyond_m is not None and contacts == 0:
            gave_up = True  # nothing holds the object: the first push carries it away
        force = p.force_per_mass * body.mass
        done = squeeze_n
        for direction in p.push_directions if not gave_up else ():
            f = (force * np.asarray(direction, dtype=np.float32)).astype(np.float32)
            for step in range(p.push_steps * p.substeps):
                body.add_force_torque(f, np.zeros(3, dtype=np.float32))
                scene.step()
                done += 1
                if give_up_beyond_m is not None and step % GIVE_UP_CHECK == GIVE_UP_CHECK - 1:
                    gave_up = self._beyond(body, after_squeeze, give_up_beyond_m)
                    if gave_up:
                        break
                if rule is not None and done % CHECK_EVERY == 0:
                    stop = self._exit_check(rule, body, done, start, after_squeeze)
                    if stop is not None:
                        break
            if gave_up or stop is not None:
                break
        squeeze = float(np.linalg.norm(after_squeeze - start))
        if stop is not None:
            return self._stopped(stop, pen, t0, squeeze, contacts)
        end = np.asarray(body.entity.pose.p, dtype=np.float64)
        final = float(np.linalg.norm(end - after_squeeze)) or squeeze  # given up in the squeeze: how far it went
        ok = bool(np.isfinite(final) and final <= p.threshold_m and not gave_up)
        if p.max_penetration_mm is not None:
            ok = ok and pen <= p.max_penetration_mm
        return TrialResult(
            success=ok,
            final_displacement_m=final if np.isfinite(final) else float("inf"),
            squeeze_displacement_m=squeeze,
            penetration_mm=float(pen),
            contact_links=contacts,
            sim_seconds=time.perf_counter() - t0,
        )

    @staticmethod
    def _stopped(stop: ExitDecision, pen: float, t0: float, squeeze: float | None = None,
                 contacts: int = 0) -> TrialResult:
        """A trial the exact exit ended: a failure, with the closed form's displacements (stopped in
        the squeeze, no link could touch the object: no contacts after it)."""
        return TrialResult(success=False, final_displacement_m=stop.final_displacement_m,
                           squeeze_displacement_m=stop.squeeze_displacement_m if squeeze is None else squeeze,
                           penetration_mm=float(pen), contact_links=contacts,
                           sim_seconds=time.perf_counter() - t0, stopped_at_step=stop.step)
