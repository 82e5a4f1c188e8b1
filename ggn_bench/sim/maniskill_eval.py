"""The perturbation test in ManiSkill3 (``--sim-backend maniskill``): batched on GPU PhysX, one
environment per process on ManiSkill3's CPU backend.

The protocol is the one of :mod:`ggn_bench.sim.sapien_eval` (the constants of ``Protocol``, the
squeeze targets of ``contact.squeeze``, the six force phases, the success rule), with the hand
loaded from the same physics-only URDF (``hand_physics.physics_urdf``), the same drive force
limits (``drive_force_limits``), the same loader material and link density, and the object
from the same convex parts at the protocol's density. One batch is one fresh ManiSkill3 scene
(a reconfigure): env ``i`` holds one hand at grasp ``i``'s pose and its own object, so objects
and grasps vary across environments. On the CPU backend a batch is one trial, so, as in the
SAPIEN evaluator, a trial's outcome depends only on its grasp.

What ManiSkill3 makes different, and how it is handled (measured in ``docs/maniskill.md``):

* **Stepping.** ``env.step(None)`` is one control step of ``Protocol.substeps`` PhysX steps
  (sim_freq = substeps / dt, control_freq = 1 / dt); drive targets are set once per trial at
  reset, as the SAPIEN evaluator sets them once per scene.
* **External forces.** Applied in ``_before_simulation_step``, before every PhysX step: on CPU
  with ``add_force_torque`` at the centre of mass (as ``sapien_eval``), on GPU by writing
  ``cuda_rigid_body_force`` (what ``Actor.apply_force`` does).
* **Escaped objects.** Parallel environments share one PhysX scene, ``SimConfig.spacing`` apart;
  an object thrown out of its hand would keep flying into its neighbours. An object farther
  than ``ESCAPE_M`` (checked every ``ESCAPE_CHECK`` control steps) from where it started (during
  the squeeze) or from where the squeeze left it (during the pushes) is stopped and parked there:
  the trial fails, and its row keeps the distance reached (>= ``ESCAPE_M``), not the final one.
  The same rule runs on CPU, so CI tests it.
* **The exact early exit** (``Protocol.early_exit``, ``sim/early_exit.py``) is not used here:
  the environments of a batch step together, so stopping one saves nothing until all are done,
  and the escape rule above already parks lost objects. Every step runs; outcomes are the same.
* **Contact links.** On CPU counted as ``sapien_eval`` does (links with a contact point closer
  than 1 mm); on GPU there is no contact list: links whose pairwise contact force with the object
  is non-zero. The count is recorded, never part of success.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ggn_bench.contact.squeeze import squeeze_targets
from ggn_bench.errors import GGNError
from ggn_bench.hands.model import HandModel
from ggn_bench.sim.hand_physics import (
    drive_force_limits,
    inertia_problems,
    physics_urdf,
    virtual_joint_values,
)
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.sapien_eval import GraspEvaluator
from ggn_bench.sim.trial import SimObject, SimulatorError, TrialResult, failed_trial

INSTALL_HINT = 'pip install -e ".[gpu]" (ManiSkill3; keeps the pinned torch: see docs/maniskill.md)'
try:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # libvulkan, gymnasium and ManiSkill start-up notices
        import sapien
        from mani_skill.envs.sapien_env import BaseEnv
        from mani_skill.utils.building.actor_builder import ActorBuilder
        from mani_skill.utils.structs import Actor, Pose
        from mani_skill.utils.structs.types import (
            DefaultMaterialsConfig,
            GPUMemoryConfig,
            SceneConfig,
            SimConfig,
        )
except ImportError as exc:  # the optional extra is not installed
    raise GGNError(f"--sim-backend maniskill needs ManiSkill3, which is not importable ({exc}): "
                   f"{INSTALL_HINT}") from None

ESCAPE_M = 1.0  # m: an object this far from its reference is parked (50x the success threshold)
ESCAPE_CHECK = 5  # control steps between the checks (an object at 10 m/s moves 0.5 m between two)
CONTACT_SEPARATION_M = 1e-3  # a contact point this close counts its link (as sapien_eval)
SPACING_M = 5.0  # between parallel environments (ManiSkill3's default)
MAX_ENVS = 4096  # parallel environments of one GPU batch of ManiSkillEvaluator.run
GC_EVERY = 50  # CPU scenes between the garbage collections of BaseEnv._clear
BACKENDS = {"cpu": "physx_cpu", "gpu": "physx_cuda"}


@dataclass(frozen=True)
class EnvTrial:
    """One environment of a batch: which object, the hand's root pose and its joint values."""

    obj: int  # index into the batch's objects
    root_T: np.ndarray  # (4, 4) root link in the object frame
    start: dict[str, float]  # every driven joint's start value (mimic and virtual joints included)
    target: dict[str, float]  # and its drive target


@dataclass(frozen=True)
class BatchOutcome:
    """Object positions and contact counts of one batch, per environment (object frame)."""

    start: np.ndarray  # (N, 3)
    after_squeeze: np.ndarray  # (N, 3)
    end: np.ndarray  # (N, 3)
    escaped: np.ndarray  # (N,) bool: parked beyond ESCAPE_M
    contacts: np.ndarray  # (N,) int
    seconds: float  # wall time of the whole batch, scene building included


def sim_config(protocol: Protocol, num_envs: int) -> SimConfig:
    """The protocol's physics as a ManiSkill3 SimConfig (contact buffers sized for num_envs)."""
    p = protocol
    sim_freq, control_freq = round(p.substeps / p.dt), round(1.0 / p.dt)
    if not np.isclose(sim_freq * p.dt, p.substeps) or sim_freq % control_freq:
        raise GGNError(f"protocol dt={p.dt:g} s, substeps={p.substeps}: ManiSkill3 needs whole step frequencies")
    return SimConfig(
        spacing=SPACING_M, sim_freq=sim_freq, control_freq=control_freq,
        gpu_memory_config=GPUMemoryConfig(max_rigid_contact_count=max(2**19, num_envs * 1024),
                                          max_rigid_patch_count=max(2**18, num_envs * 512)),
        scene_config=SceneConfig(
            gravity=[0.0, 0.0, -p.gravity], contact_offset=p.contact_offset, rest_offset=p.rest_offset,
            solver_position_iterations=p.position_iterations, solver_velocity_iterations=p.velocity_iterations,
            enable_pcm=True, enable_tgs=p.solver == "tgs", enable_enhanced_determinism=True),
        default_materials_config=DefaultMaterialsConfig(p.friction, p.friction, p.restitution),
    )


class _PartsBuilder(ActorBuilder):
    """An actor builder whose collision shapes are convex parts given as vertices (as
    ``sapien_eval`` builds the object), not mesh files."""

    def __init__(self, parts: list[np.ndarray], material, density: float) -> None:
        super().__init__()
        self._parts, self._material, self._density = parts, material, density

    def build_physx_component(self, link_parent=None):
        body = sapien.physx.PhysxRigidDynamicComponent()
        for verts in self._parts:
            shape = sapien.physx.PhysxCollisionShapeConvexMesh(
                vertices=verts, scale=np.ones(3, dtype=np.float32), material=self._material)
            shape.set_density(self._density)
            body.attach(shape)
        body.name = self.name
        return body


def _raw_pose(T: np.ndarray) -> np.ndarray:
    pose = sapien.Pose(np.asarray(T, dtype=np.float32))
    return np.concatenate([pose.p, pose.q]).astype(np.float32)


class GraspEnv(BaseEnv):
    """N environments of one hand: env ``i`` holds ``trials[i]`` on ``objects[trials[i].obj]``.

    Built by the first reset; :meth:`load` and ``reset(options={"reconfigure": True})`` build the
    next batch in a fresh scene. No agent, no sensors, no rendering (no render device here)."""

    SUPPORTED_OBS_MODES = ("none",)
    SUPPORTED_REWARD_MODES = ("none",)
    SUPPORTED_ROBOTS = None

    def __init__(self, urdf: str, efforts: dict[str, float], objects: list[list[np.ndarray]],
                 trials: list[EnvTrial], protocol: Protocol, sim_backend: str = "physx_cpu") -> None:
        self.urdf, self.efforts, self.objects, self.protocol = urdf, efforts, objects, protocol
        self.trials = trials
        self.force: torch.Tensor | None = None  # (N, 3) N, applied before every PhysX step
        super().__init__(num_envs=len(trials), obs_mode="none", reward_mode="none", render_mode=None,
                         render_backend="none", sim_backend=sim_backend, sensor_configs={},
                         human_render_camera_configs={}, viewer_camera_configs={},
                         sim_config=sim_config(protocol, len(trials)), enhanced_determinism=True)

    def load(self, trials: list[EnvTrial]) -> None:
        """The next batch (same number of environments), in a fresh scene."""
        if len(trials) != self.num_envs:
            raise GGNError(f"a batch of {len(trials)} trials for {self.num_envs} environments")
        self.trials = trials
        self.reset(options={"reconfigure": True})

    @property
    def _default_sim_config(self) -> SimConfig:
        return sim_config(self.protocol, len(self.trials))

    def _load_agent(self, options: dict, *args: Any, **kwargs: Any) -> None:
        self.agent = None  # the hand is an articulation of the task, not a controlled agent

    def get_state_dict(self):
        return self.scene.get_sim_state()

    def _clear(self) -> None:
        """BaseEnv._clear, with its ``gc.collect()`` (370 ms, a third of a CPU trial; it frees GPU
        memory) only every ``GC_EVERY`` scenes on the CPU backend."""
        self._cleared = getattr(self, "_cleared", 0) + 1
        if self._sim_device.is_cuda() or self._cleared % GC_EVERY == 0:
            super()._clear()
            return
        self._close_viewer()
        self.agent, self.scene = None, None
        self._sensors, self._human_render_cameras, self._hidden_objects = {}, {}, []

    def _load_scene(self, options: dict) -> None:
        p = self.protocol
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        loader.set_material(p.friction, p.friction, p.restitution)
        loader.set_density(p.link_density)
        builder = loader.parse(self.urdf)["articulation_builders"][0]
        for lb in builder.link_builders:
            lb.visual_records = []
            if not p.self_collision:  # as sapien_eval.hand_articulation_builder
                lb.collision_groups[2] |= 1 << 30
        roots = np.stack([_raw_pose(t.root_T) if p.root == "fixed" else _raw_pose(np.eye(4)) for t in self.trials])
        builder.initial_pose = Pose.create(torch.as_tensor(roots))
        self.hand = builder.build(name="hand", fix_root_link=True)
        for name, joint in self.hand.active_joints_map.items():
            joint.set_drive_properties(p.stiffness, p.damping, self.efforts[name], "force")
        material = sapien.physx.PhysxMaterial(p.friction, p.friction, p.restitution)
        actors = []
        for i, t in enumerate(self.trials):
            b = _PartsBuilder(self.objects[t.obj], material, p.density)
            b.set_scene(self.scene)
            b.set_scene_idxs([i])
            b.initial_pose = sapien.Pose()
            actors.append(b.build(name=f"object-{i}"))
        self.obj = Actor.merge(actors, name="object")
        self.mass = torch.as_tensor([float(body.mass) for body in self.obj._bodies], dtype=torch.float32)

    def _joint_array(self, key: str) -> torch.Tensor:
        names = [j.name for j in self.hand.active_joints]
        values = [[getattr(t, key)[n] for n in names] for t in self.trials]
        return torch.as_tensor(values, dtype=torch.float32, device=self.device)

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict) -> None:
        start, target = self._joint_array("start"), self._joint_array("target")
        self.hand.set_qpos(start)
        self.hand.set_qvel(torch.zeros_like(start))
        self.hand.set_joint_drive_targets(target, self.hand.active_joints)
        self.hand.set_joint_drive_velocity_targets(torch.zeros_like(target), self.hand.active_joints)
        identity = torch.as_tensor(np.tile([0, 0, 0, 1, 0, 0, 0], (self.num_envs, 1)), dtype=torch.float32,
                                   device=self.device)
        self.obj.set_pose(Pose.create(identity))
        self.obj.set_linear_velocity(torch.zeros((self.num_envs, 3), device=self.device))
        self.obj.set_angular_velocity(torch.zeros((self.num_envs, 3), device=self.device))
        self.force = None

    def _before_simulation_step(self) -> None:
        if self.force is None:
            return
        if self.gpu_sim_enabled:
            self.scene.px.cuda_rigid_body_force.torch()[self.obj._body_data_index, :3] = self.force
            self.scene.px.gpu_apply_rigid_dynamic_force()
        else:
            for body, f in zip(self.obj._bodies, self.force.cpu().numpy().astype(np.float32), strict=True):
                body.add_force_torque(f, np.zeros(3, dtype=np.float32))

    # ---- what the protocol reads -----------------------------------------------------------
    def object_positions(self) -> np.ndarray:
        return self.obj.pose.p.detach().cpu().numpy().astype(np.float64).reshape(self.num_envs, 3)

    def park(self, parked: np.ndarray, where: np.ndarray) -> None:
        """Stop the objects of the environments ``parked`` at ``where`` (N, 3)."""
        pose = self.obj.pose.raw_pose.clone()
        mask = torch.as_tensor(parked, device=pose.device)
        pose[mask, :3] = torch.as_tensor(where[parked], dtype=pose.dtype, device=pose.device)
        lin, ang = self.obj.linear_velocity.clone(), self.obj.angular_velocity.clone()
        lin[mask], ang[mask] = 0.0, 0.0
        self.obj.set_pose(Pose.create(pose))
        self.obj.set_linear_velocity(lin)
        self.obj.set_angular_velocity(ang)
        if self.gpu_sim_enabled:
            self.scene.px.gpu_apply_rigid_dynamic_data()

    def contact_links(self) -> np.ndarray:
        """Hand links touching each environment's object (see the module docstring)."""
        if not self.gpu_sim_enabled:
            links = set()
            body = self.obj._bodies[0]
            for c in self.scene.get_contacts():
                if body not in c.bodies:
                    continue
                other = c.bodies[1] if c.bodies[0] is body else c.bodies[0]
                if any(pt.separation < CONTACT_SEPARATION_M for pt in c.points):
                    links.add(other.entity.name)
            return np.array([len(links)])
        touching = [self.scene.get_pairwise_contact_forces(self.obj, link).norm(dim=-1) > 0 for link in self.hand.links]
        return torch.stack(touching, dim=1).sum(dim=1).cpu().numpy()


def simulate(env: GraspEnv) -> BatchOutcome:
    """The squeeze, then the six pushes, on the batch ``env`` was built with (after its reset)."""
    p = env.protocol
    t0 = time.perf_counter()
    start = env.object_positions()
    escaped = np.zeros(env.num_envs, dtype=bool)
    parked_at = start.copy()

    def steps(n: int, origin: np.ndarray) -> None:
        for step in range(n):
            env.step(None)
            if step % ESCAPE_CHECK != ESCAPE_CHECK - 1:
                continue
            now = env.object_positions()
            away = ~(np.linalg.norm(now - origin, axis=1) <= ESCAPE_M)  # NaN counts as away
            new = away & ~escaped
            if new.any():
                parked_at[new] = np.where(np.isfinite(now[new]), now[new], origin[new] + ESCAPE_M)
                escaped[new] = True
            if escaped.any():
                env.park(escaped, parked_at)

    steps(p.squeeze_steps, start)
    after = env.object_positions()
    contacts = env.contact_links()
    for direction in p.push_directions:
        push = p.force_per_mass * env.mass[:, None] * torch.as_tensor(direction, dtype=torch.float32)[None]
        push[torch.as_tensor(escaped)] = 0.0
        env.force = push.to(env.device)
        steps(p.push_steps, after)
    env.force = None
    return BatchOutcome(start, after, env.object_positions(), escaped, contacts, time.perf_counter() - t0)


def outcome(b: BatchOutcome, i: int, pen: float, protocol: Protocol, seconds: float) -> TrialResult:
    """Environment ``i``'s trial by the success rule of ``sapien_eval`` (and a parked object fails)."""
    squeeze = float(np.linalg.norm(b.after_squeeze[i] - b.start[i]))
    final = float(np.linalg.norm(b.end[i] - b.after_squeeze[i])) or squeeze
    ok = bool(np.isfinite(final) and final <= protocol.threshold_m and not b.escaped[i])
    if protocol.max_penetration_mm is not None:
        ok = ok and pen <= protocol.max_penetration_mm
    return TrialResult(success=ok, final_displacement_m=final if np.isfinite(final) else float("inf"),
                       squeeze_displacement_m=squeeze, penetration_mm=float(pen),
                       contact_links=int(b.contacts[i]), sim_seconds=seconds)


def env_trials(hand: HandModel, protocol: Protocol, q: np.ndarray, root_T: np.ndarray,
               obj: np.ndarray | int = 0) -> list[EnvTrial]:
    """The protocol's start and target joint values of grasps q (n, J) at root poses (n, 4, 4)."""
    p = protocol
    outer, inner, _ = squeeze_targets(hand, q, root_T, p.outer_fraction, p.inner_fraction)
    full_outer = hand.full_q(torch.as_tensor(outer)).numpy()
    full_inner = hand.full_q(torch.as_tensor(inner)).numpy()
    objs = np.broadcast_to(np.asarray(obj), (len(q),))
    names = hand.movable_joint_names
    out = []
    for i in range(len(q)):
        start, target = dict(zip(names, map(float, full_outer[i]))), dict(zip(names, map(float, full_inner[i])))
        if p.root == "virtual_joints":
            held = virtual_joint_values(root_T[i])
            start, target = {**start, **held}, {**target, **held}
        out.append(EnvTrial(int(objs[i]), np.asarray(root_T[i], dtype=np.float64), start, target))
    return out


def object_parts(obj: SimObject) -> list[np.ndarray]:
    return [np.asarray(part.vertices, dtype=np.float32) for part in obj.convex_parts]


class BatchSimulator:
    """Trials of one hand on any objects, ``num_envs`` at a time, in one process.

    ``backend``: "cpu" (ManiSkill3's CPU PhysX: one environment) or "gpu" (SAPIEN's GPU PhysX)."""

    def __init__(self, hand: HandModel, objects: list[SimObject], protocol: Protocol | None = None,
                 backend: str = "cpu", num_envs: int = 1) -> None:
        if backend not in BACKENDS:
            raise GGNError(f"ManiSkill3 backend '{backend}': choose one of {', '.join(BACKENDS)}")
        if backend == "cpu" and num_envs != 1:
            raise GGNError(f"ManiSkill3's CPU backend runs one environment per process, not {num_envs}")
        self.hand, self.protocol, self.backend, self.num_envs = hand, protocol or Protocol(), backend, num_envs
        self.objects = [object_parts(o) for o in objects]
        self._urdf = str(physics_urdf(hand, self.protocol))
        self._efforts = drive_force_limits(hand, self.protocol)
        self._env: GraspEnv | None = None

    def _environment(self, trials: list[EnvTrial]) -> GraspEnv:
        if self._env is None:
            try:
                self._env = GraspEnv(self._urdf, self._efforts, self.objects, trials, self.protocol,
                                     BACKENDS[self.backend])
            except (AssertionError, RuntimeError, ValueError) as exc:  # SAPIEN's loader asserts
                bad = inertia_problems(self.hand.urdf_path)
                links = f" (links whose inertia no rigid body has: {', '.join(b.link for b in bad)})" if bad else ""
                raise SimulatorError(f"hand '{self.hand.name}' ({self.hand.urdf_path}): ManiSkill3 refused it: "
                                     f"{exc or type(exc).__name__}{links}") from None
        else:
            self._env.load(trials)
        return self._env

    def run(self, trials: list[EnvTrial], pen: np.ndarray) -> list[TrialResult]:
        """One TrialResult per trial, in order; the last batch is padded with its first trial."""
        results: list[TrialResult] = []
        for k in range(0, len(trials), self.num_envs):
            chunk = trials[k:k + self.num_envs]
            padded = chunk + [chunk[0]] * (self.num_envs - len(chunk))
            try:
                env = self._environment(padded)
                b = simulate(env)
            except SimulatorError as exc:
                results += [failed_trial(str(exc))] * len(chunk)
                continue
            except (AssertionError, RuntimeError) as exc:  # PhysX/SAPIEN refusing a scene
                reason = f"hand '{self.hand.name}': ManiSkill3 refused the trial: {type(exc).__name__}: {exc}"
                results += [failed_trial(reason)] * len(chunk)
                continue
            per = b.seconds / len(padded)
            results += [outcome(b, i, float(pen[k + i]), self.protocol, per) for i in range(len(chunk))]
        return results

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None


def default_backend() -> str:
    """"gpu" where CUDA is available (SAPIEN's GPU PhysX), else ManiSkill3's "cpu" backend."""
    return "gpu" if torch.cuda.is_available() else "cpu"


class ManiSkillEvaluator(GraspEvaluator):
    """``GraspEvaluator``'s interface on ManiSkill3, so the runner picks either by name.

    ``backend=None``: :func:`default_backend`. On GPU the grasps of one ``run`` call are one batch
    (at most ``MAX_ENVS`` environments each); on CPU one environment runs them one by one."""

    def __init__(self, hand: HandModel, obj: SimObject, protocol: Protocol | None = None,
                 backend: str | None = None) -> None:
        super().__init__(hand, obj, protocol)
        self.backend = backend or default_backend()
        self._batch = BatchSimulator(hand, [obj], self.protocol, "cpu") if self.backend == "cpu" else None

    def run(self, q: np.ndarray, root_T: np.ndarray, give_up_beyond_m: float | None = None) -> list[TrialResult]:
        """Trials for grasps q (n, J) at root-link poses root_T (n, 4, 4) in the object frame."""
        if give_up_beyond_m is not None:
            raise GGNError("give_up_beyond_m (training-data synthesis) is a SAPIEN-evaluator option; "
                           "the ManiSkill3 backend runs the benchmark's full protocol only")
        q = np.asarray(q, dtype=np.float64).reshape(-1, self.hand.dof)
        root_T = np.asarray(root_T, dtype=np.float64).reshape(-1, 4, 4)
        if not len(q):
            return []
        pen = self.penetration_mm(q, root_T)
        trials = env_trials(self.hand, self.protocol, q, root_T)
        if self._batch is not None:
            return self._batch.run(trials, pen)
        batch = BatchSimulator(self.hand, [self.obj], self.protocol, self.backend, min(len(trials), MAX_ENVS))
        try:
            return batch.run(trials, pen)
        finally:
            batch.close()
