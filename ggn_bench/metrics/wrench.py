"""Contact wrenches: friction cones linearised into edges, in one force-torque frame.

Conventions (docs/metrics.md): a contact is a point on the object's surface with the unit
normal along which the hand pushes, *into* the object. A wrench is ``(f, (p - origin) x f /
length)``: torques are taken about ``origin`` (the object's centre of mass in a run) and divided
by a characteristic ``length`` (the object's radius about it), so that force and torque share
a unit and the metrics do not change with the object's size. Every friction-cone edge carries
a unit normal force, so the wrench sets are "per newton of total normal force".

Planar contacts (points and normals of dimension 2) give 3-D wrenches ``(fx, fy, tz)``, whose
friction cones have exactly two edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FRICTION_EDGES = 8  # DexGraspBench's num_friction_approx (docs/metrics.md)
WRENCH_DIM = {2: 3, 3: 6}  # contact dimension -> wrench dimension


@dataclass(frozen=True)
class ContactSet:
    """Contact points on the object and their inward unit normals, (n, d) each, d in {2, 3}."""

    points: np.ndarray
    normals: np.ndarray

    def __post_init__(self) -> None:
        p, n = np.asarray(self.points, float), np.asarray(self.normals, float)
        if p.ndim != 2 or p.shape != n.shape or p.shape[1] not in (2, 3):
            raise ValueError(f"contact points and normals must both be (n, 2) or (n, 3), got {p.shape} and {n.shape}")
        norms = np.linalg.norm(n, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError("a contact normal has zero length")
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "normals", n / norms[:, None])

    def __len__(self) -> int:
        return len(self.points)

    @property
    def dim(self) -> int:
        return int(self.points.shape[1])


@dataclass(frozen=True)
class WrenchFrame:
    """How contact forces become wrenches: friction, cone edges, torque origin and length."""

    friction: float
    origin: np.ndarray
    length: float = 1.0  # m; torques are divided by it
    edges: int = FRICTION_EDGES  # edges of a 3-D cone (a planar cone always has 2)

    def __post_init__(self) -> None:
        if not (self.friction >= 0 and np.isfinite(self.friction)):
            raise ValueError(f"friction must be a finite number >= 0, got {self.friction}")
        if not (self.length > 0 and np.isfinite(self.length)):
            raise ValueError(f"the torque length must be a positive number, got {self.length}")
        if self.edges < 3:
            raise ValueError(f"a linearised 3-D friction cone needs at least 3 edges, got {self.edges}")
        object.__setattr__(self, "origin", np.asarray(self.origin, float))


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (n, 3) per unit normal (n, 3), right-handed with it; deterministic."""
    # the world axis least aligned with each normal keeps the cross product well conditioned
    helper = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normals, t1)


def cone_edges(contacts: ContactSet, friction: float, edges: int = FRICTION_EDGES) -> np.ndarray:
    """Edge forces (n, k, d) of each contact's linearised cone, normal component 1.

    3-D: ``k = edges`` forces ``n + mu (cos a t1 + sin a t2)`` at ``a = 2 pi j / k``, on the
    cone's boundary (an inscribed pyramid). Planar: ``n +- mu t``. Frictionless: the normal."""
    n = contacts.normals
    if friction == 0:
        return n[:, None, :]
    if contacts.dim == 2:
        t = np.stack([-n[:, 1], n[:, 0]], axis=1)
        return np.stack([n + friction * t, n - friction * t], axis=1)
    t1, t2 = tangent_basis(n)
    a = 2.0 * np.pi * np.arange(edges) / edges
    tangential = np.cos(a)[None, :, None] * t1[:, None, :] + np.sin(a)[None, :, None] * t2[:, None, :]
    return n[:, None, :] + friction * tangential


def to_wrenches(points: np.ndarray, forces: np.ndarray, frame: WrenchFrame) -> np.ndarray:
    """Wrenches (..., 6) of forces (..., 3) at points (..., 3); planar: (..., 3) of (..., 2)."""
    r = (points - frame.origin) / frame.length
    if points.shape[-1] == 2:
        torque = r[..., 0] * forces[..., 1] - r[..., 1] * forces[..., 0]
        return np.concatenate([forces, torque[..., None]], axis=-1)
    return np.concatenate([forces, np.cross(r, forces)], axis=-1)


def primitive_wrenches(contacts: ContactSet, frame: WrenchFrame) -> np.ndarray:
    """All cone-edge wrenches (n * k, w) of a contact set: the generators of its wrench space."""
    forces = cone_edges(contacts, frame.friction, frame.edges)
    points = np.broadcast_to(contacts.points[:, None, :], forces.shape)
    return to_wrenches(points, forces, frame).reshape(-1, WRENCH_DIM[contacts.dim])


def normal_wrenches(contacts: ContactSet, frame: WrenchFrame) -> np.ndarray:
    """The wrench (n, w) of a unit normal force at each contact (the columns of G n)."""
    return to_wrenches(contacts.points, contacts.normals, frame)
