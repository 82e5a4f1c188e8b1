"""Protocol: every physics constant of the perturbation test, hashed into each result row.

Defaults reproduce the evaluation of DRO-Grasp (reused by TRO-Grasp and GraspGraphNet):
zero gravity, dt 1/100 s with 2 substeps, TGS with 8 position / 0 velocity iterations,
contact offset 0.01 m, rest offset 0, friction 3 on hand and object, object density
500 kg/m^3, position drives with stiffness 1000 / damping 200, a squeeze that starts 25 %
towards the opening limit and drives 15 % towards the closing limit for 100 steps, then
0.5 * m newtons along +x +y +z -x -y -z for 100 steps each; success when the object ends
within 2 cm of where the squeeze left it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from typing import Any

PUSH_DIRECTIONS: tuple[tuple[float, float, float], ...] = (
    (1, 0, 0), (0, 1, 0), (0, 0, 1), (-1, 0, 0), (0, -1, 0), (0, 0, -1),
)


@dataclass(frozen=True)
class Protocol:
    """Physics and success criterion of one grasp trial (SI units)."""

    dt: float = 0.01
    substeps: int = 2
    gravity: float = 0.0  # m/s^2 along -z of the object frame
    solver: str = "tgs"
    position_iterations: int = 8
    velocity_iterations: int = 0
    contact_offset: float = 0.01
    rest_offset: float = 0.0
    friction: float = 3.0  # static and dynamic, hand and object
    restitution: float = 0.0
    density: float = 500.0
    stiffness: float = 1000.0
    damping: float = 200.0
    drive_force_limit: float | None = None  # None: each joint's URDF effort limit
    outer_fraction: float = 0.25  # start q moves this far towards the opening limit
    inner_fraction: float = 0.15  # drive target moves this far towards the closing limit
    squeeze_steps: int = 100
    push_steps: int = 100
    force_per_mass: float = 0.5  # N per kg of object
    push_directions: tuple[tuple[float, float, float], ...] = PUSH_DIRECTIONS
    threshold_m: float = 0.02
    self_collision: bool = True  # DRO-Grasp's setting is not established (docs/hands-physics.md)
    max_penetration_mm: float | None = None  # None: protocol success ignores penetration
    # ---- how a hand's URDF becomes simulated links (docs/hands-physics.md has the sources) ----
    # A drive whose URDF effort is 0 or missing gets this force limit (N m; None: 0 stays 0, a
    # drive without force). PhysX takes a 0 limit literally; the reference Allegro writes 0.
    zero_effort_nm: float | None = 10.0
    # A link whose <inertial> is not physical (mass <= 0, inertia not positive definite or
    # against the triangle inequality): "geometry" computes mass and inertia from its collision
    # shapes at link_density, as SAPIEN and Isaac Gym do for a link without an inertial;
    # "error" refuses the hand, naming the link.
    invalid_inertia: str = "geometry"
    link_density: float = 1000.0  # kg/m^3, SAPIEN's and Isaac Gym's default
    # "fixed": the hand's root link is fixed at the grasp pose. "virtual_joints": as in
    # DRO-Grasp's validator, the root hangs from a fixed world link by six position-driven
    # joints (x, y, z, then intrinsic X, Y, Z rotations) holding the grasp pose, so the palm
    # yields a little under load (stiffness/damping as every drive, no force limit).
    root: str = "fixed"
    # Stop a trial once its failure is certain (sim/early_exit.py: no hand link can reach the
    # object again, and its free flight ends beyond the threshold): the outcome is that of the
    # full simulation by construction; the stopped trial's displacements are the closed form's.
    # Runs made before it ran every step (LEGACY); ``--no-early-exit`` does so too.
    early_exit: bool = True

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["push_directions"] = [list(v) for v in self.push_directions]
        return d

    @property
    def hash(self) -> str:
        """Of every field, except those still at the value of a run made before the field
        existed (LEGACY): such a run's recorded hash stays its own."""
        d = {k: v for k, v in self.to_dict().items() if not (k in LEGACY and LEGACY[k] == v)}
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]

    def replace(self, **changes: Any) -> Protocol:
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Protocol:
        """The inverse of :meth:`to_dict`, hash included: numbers are kept as they were written
        (1, not 1.0), since the hash is of their JSON text."""
        d = {**LEGACY, **d}  # a run made before a field existed ran with its legacy value
        if "push_directions" in d:
            d["push_directions"] = tuple(tuple(v) for v in d["push_directions"])
        return cls(**d)


# Fields added after runs were recorded, with the behaviour those runs had: an effort of 0
# stayed 0, an invalid inertia went to the simulator as written (SAPIEN asserted), and every
# trial ran all its steps.
LEGACY: dict[str, Any] = {"zero_effort_nm": None, "invalid_inertia": "urdf", "link_density": 1000.0, "root": "fixed",
                          "early_exit": False}
ROOT_MODES = ("fixed", "virtual_joints")
INERTIA_POLICIES = ("geometry", "error", "urdf")
