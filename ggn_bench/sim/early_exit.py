"""The exact early exit: a trial stops being simulated once its failure is certain.

The argument (docs/reproducibility.md, "The exact early exit", with its measurements):

1. **Reach.** The hand's root is fixed, so in every configuration its joints allow, each point
   of its collision shapes lies in one of a few fixed spheres (:class:`ReachSpheres`): a link rigid
   with the root inside the bounding sphere of each of its shapes; a link below a moving joint
   inside the sphere about the pivot of the first moving joint of its chain (a fixed point), whose
   radius is the pivot-to-pivot path down to the link plus the link's shapes' reach from its own
   pivot. A revolute joint keeps every distance to its pivot; a prismatic one adds its travel.
2. **Free flight.** PhysX makes contacts only between shapes closer than the sum of their contact
   offsets. While the object's bounding sphere (about its centre of mass) stays farther than
   that, plus one step's travel, from every reach sphere, nothing touches it: it is a free body
   under the protocol's schedule of forces (zero gravity, no linear damping: both checked), and
   PhysX integrates its centre of mass semi-implicitly (v += a h, then x += v h), so its whole
   remaining path follows from its position and velocity now (:func:`free_path`).
3. **Sleep.** PhysX may put a slow body without forces to sleep, zeroing its velocity. During the
   pushes a force is applied every step, which keeps it awake; during the squeeze (no force) the
   exit waits until the object is faster than ``SLEEP_SAFETY`` times the speed whose kinetic
   energy is the sleep threshold, where it cannot sleep.
4. **Decision.** If the whole remaining path stays out of reach, the final centre of mass is known,
   the object's origin lies within |c| of it (c: the centre of mass in the object frame, whatever
   the rotation), and the trial fails for certain when even the nearest such point is farther than
   the threshold plus a float margin (``FLOAT_MARGIN_M`` and ``FLOAT_MARGIN_RELATIVE`` of the
   distance flown) from the post-squeeze position. Only then does it stop;
   a trial that might still succeed is always simulated in full.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ggn_bench.sim.protocol import Protocol

# PhysX integrates in float32, so the simulated path leaves the closed form by a little that grows
# with the distance flown: measured 2e-5 m after 1,400 steps near the origin, and at most 5e-5 of
# the distance on 5,104 stopped bench40 trials (2 mm for an object thrown 40 m); the margin is 20x that
FLOAT_MARGIN_M = 1e-3
FLOAT_MARGIN_RELATIVE = 1e-3
SLEEP_SAFETY = 1.5
CHECK_EVERY = 20  # simulator steps between exit checks; a step without contacts costs about 50 us here
RETRY_AFTER = 100  # steps before the full test runs again after it found the object still in reach


@dataclass(frozen=True)
class ReachSpheres:
    """Spheres in the hand's root frame that hold every collision shape in every configuration."""

    centres: np.ndarray  # (K, 3)
    radii: np.ndarray  # (K,)
    contact_offset: float  # the largest contact offset of the hand's shapes

    def in_world(self, root_T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.centres @ root_T[:3, :3].T + root_T[:3, 3], self.radii


def _pose_matrix(pose) -> np.ndarray:
    return np.asarray(pose.to_transformation_matrix(), dtype=np.float64)


def shape_reach(shape) -> tuple[np.ndarray, float]:
    """A collision shape's centre in its link's frame and its radius about that centre."""
    T = _pose_matrix(shape.local_pose)
    kind = type(shape).__name__
    if kind.endswith("Box"):
        r = float(np.linalg.norm(np.asarray(shape.half_size, dtype=np.float64)))
    elif kind.endswith("Sphere"):
        r = float(shape.radius)
    elif kind.endswith("Capsule"):
        r = float(shape.radius) + float(shape.half_length)
    elif kind.endswith("Cylinder"):
        r = float(np.hypot(float(shape.radius), float(shape.half_length)))
    elif hasattr(shape, "vertices"):  # convex or triangle mesh: its vertices, scaled, about the frame
        v = np.asarray(shape.vertices, dtype=np.float64) * np.asarray(shape.scale, dtype=np.float64)
        centre = (v.min(axis=0) + v.max(axis=0)) / 2
        return T[:3, :3] @ centre + T[:3, 3], float(np.linalg.norm(v - centre, axis=1).max())
    else:
        raise ValueError(f"no reach bound for a collision shape of type {kind}")
    return T[:3, 3], r


def reach_spheres(robot) -> ReachSpheres:
    """:class:`ReachSpheres` of a fixed-root SAPIEN articulation, from its joint chain and shapes."""
    root = robot.get_root()
    to_root = np.linalg.inv(_pose_matrix(root.entity_pose))
    anchors: dict[int, tuple[np.ndarray, float]] = {}  # link index of the chain's first mover -> (pivot, radius)
    rigid: list[tuple[np.ndarray, float]] = []
    offset = 0.0
    for link in robot.get_links():
        shapes = [shape_reach(s) for s in link.get_collision_shapes()]
        offset = max([offset] + [float(s.contact_offset) for s in link.get_collision_shapes()])
        if not shapes:
            continue
        chain = []  # joints from the root down to this link
        node = link
        while not node.is_root:
            chain.append(node.get_joint())
            node = node.get_parent()
        chain.reverse()
        moving = [i for i, j in enumerate(chain) if j.type != "fixed"]
        if not moving:  # rigid with the root: each shape's own sphere, where it is
            T = to_root @ _pose_matrix(link.entity_pose)
            rigid += [(T[:3, :3] @ c + T[:3, 3], r) for c, r in shapes]
            continue
        first = chain[moving[0]]
        parent_T = to_root @ _pose_matrix(first.get_parent_link().entity_pose)
        pivot = parent_T[:3, :3] @ _pose_matrix(first.pose_in_parent)[:3, 3] + parent_T[:3, 3]
        path = 0.0
        for joint, below in zip(chain[moving[0]:], chain[moving[0] + 1:]):
            # both pivots in the frame of the link between them: a fixed distance
            path += float(np.linalg.norm(_pose_matrix(below.pose_in_parent)[:3, 3]
                                         - _pose_matrix(joint.pose_in_child)[:3, 3]))
            if joint.type == "prismatic":
                path += float(np.abs(np.asarray(joint.limit, dtype=np.float64)).max())
        own = _pose_matrix(chain[-1].pose_in_child)[:3, 3]
        if chain[-1].type == "prismatic":
            path += float(np.abs(np.asarray(chain[-1].limit, dtype=np.float64)).max())
        radius = path + max(float(np.linalg.norm(c - own)) + r for c, r in shapes)
        key = first.get_child_link().index
        anchors[key] = (pivot, max(radius, anchors.get(key, (pivot, 0.0))[1]))
    spheres = rigid + list(anchors.values())
    return ReachSpheres(np.array([c for c, _ in spheres]).reshape(-1, 3), np.array([r for _, r in spheres]), offset)


def force_schedule(protocol: Protocol) -> np.ndarray:
    """(N, 3) acceleration of the object at each simulator step of a trial (m/s^2): none during
    the squeeze, ``force_per_mass`` along each push direction in turn."""
    squeeze = np.zeros((protocol.squeeze_steps * protocol.substeps, 3))
    pushes = [np.tile(protocol.force_per_mass * np.asarray(d, dtype=np.float64),
                      (protocol.push_steps * protocol.substeps, 1))
              for d in protocol.push_directions]
    return np.concatenate([squeeze, *pushes])


def free_path(x: np.ndarray, v: np.ndarray, accelerations: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of a free centre of mass after each of the given steps (PhysX's
    semi-implicit Euler: the velocity first, then the position with the new velocity)."""
    vs = v + np.cumsum(accelerations * h, axis=0)
    return x + np.cumsum(vs * h, axis=0), vs


@dataclass(frozen=True)
class ExitDecision:
    """A trial whose failure is certain after ``step`` simulator steps, and what it would have recorded."""

    step: int
    final_displacement_m: float  # the closed form's estimate (rotation held at the exit's)
    final_displacement_lower_m: float  # what decided: certainly farther than this
    squeeze_displacement_m: float | None  # predicted when the exit came in the squeeze, else None


class ExitRule:
    """The exit test of one trial: the hand's reach in world, the object's bounds, the schedule."""

    def __init__(self, protocol: Protocol, spheres: ReachSpheres, root_T: np.ndarray, object_radius: float,
                 object_offset: float, com_local: np.ndarray, sleep_threshold: float) -> None:
        self.h = protocol.dt / protocol.substeps
        self.threshold = protocol.threshold_m
        self.schedule = force_schedule(protocol)
        self.squeeze_end = protocol.squeeze_steps * protocol.substeps
        self.centres, radii = spheres.in_world(root_T)
        self.clear = radii + object_radius + spheres.contact_offset + object_offset
        self.com_local = np.asarray(com_local, dtype=np.float64)
        self.c = float(np.linalg.norm(self.com_local))
        self.min_squeeze_speed = SLEEP_SAFETY * float(np.sqrt(2.0 * max(sleep_threshold, 0.0)))
        self.gate = (self.clear + self.c) ** 2  # the origin is within |c| of the centre of mass
        self.next_full = 0

    def maybe_free(self, step: int, origin: np.ndarray) -> bool:
        """The cheap gate, from the object's origin alone: False while it is certainly within reach
        (then no full test runs), or while a recent full test said so."""
        if step < self.next_full:
            return False
        d2 = ((self.centres - origin) ** 2).sum(axis=1)
        return bool((d2 > self.gate).all())

    def out_of_reach(self, step: int, com: np.ndarray, velocity: np.ndarray) -> np.ndarray | None:
        """The centre of mass after each remaining step if nothing can touch the object on the
        way (and it cannot fall asleep); else None."""
        if not (np.all(np.isfinite(com)) and np.all(np.isfinite(velocity))):
            return None
        if step < self.squeeze_end and float(np.linalg.norm(velocity)) < self.min_squeeze_speed:
            return None  # it could still fall asleep and stop before the pushes
        if np.any(np.linalg.norm(self.centres - com, axis=1) <= self.clear):
            return None  # cheap first test: within reach now
        xs, vs = free_path(com, velocity, self.schedule[step:], self.h)
        travel = float(np.linalg.norm(vs, axis=1).max()) * self.h
        path = np.concatenate([com[None], xs])
        gaps = np.linalg.norm(path[:, None, :] - self.centres[None, :, :], axis=2) - self.clear[None, :]
        return xs if gaps.min() > travel else None

    def check(self, step: int, com: np.ndarray, velocity: np.ndarray, rotation: np.ndarray,
              start_origin: np.ndarray, after_squeeze_origin: np.ndarray | None) -> ExitDecision | None:
        """An :class:`ExitDecision` if the trial fails for certain from here; else None.

        ``after_squeeze_origin``: the object's origin when the squeeze ended (None: not yet)."""
        xs = self.out_of_reach(step, com, velocity) if step < len(self.schedule) else None
        if xs is None:
            self.next_full = step + RETRY_AFTER
            return None
        final_com = xs[-1]
        held = rotation @ self.com_local  # the origin's offset from the centre of mass, at this rotation
        if after_squeeze_origin is None:  # both ends predicted: each origin within |c| of its centre of mass
            com_as = xs[self.squeeze_end - step - 1]
            lower = float(np.linalg.norm(final_com - com_as)) - 2 * self.c
            estimate = float(np.linalg.norm(final_com - com_as))
            squeeze = float(np.linalg.norm(com_as - held - start_origin))
        else:
            lower = float(np.linalg.norm(final_com - after_squeeze_origin)) - self.c
            estimate = float(np.linalg.norm(final_com - held - after_squeeze_origin))
            squeeze = None
        margin = FLOAT_MARGIN_M + FLOAT_MARGIN_RELATIVE * float(np.abs(xs).max())
        if lower <= self.threshold + margin:
            self.next_full = step + RETRY_AFTER
            return None  # it might still end within the threshold: simulate it
        return ExitDecision(step, estimate, lower, squeeze)
