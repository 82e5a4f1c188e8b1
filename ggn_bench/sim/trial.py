"""What every simulator backend returns: the trial record, its failure form, and the errors.

Free of SAPIEN and ManiSkill, so the runner, synthesis and their tests can build and read trial
results without importing a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING
from typing import Protocol as TypingProtocol

if TYPE_CHECKING:
    import trimesh


class SimObject(TypingProtocol):
    """What the simulator needs of an object (ObjectAsset satisfies it)."""

    name: str
    convex_parts: list[trimesh.Trimesh]


@dataclass(frozen=True)
class TrialResult:
    success: bool
    final_displacement_m: float
    squeeze_displacement_m: float
    penetration_mm: float
    contact_links: int
    sim_seconds: float
    failure: str | None = None  # the simulator refused the trial (the row records why)
    # the exact early exit (sim/early_exit.py) stopped the trial after this many simulator steps,
    # its failure certain; the displacements are then the closed form's (None: simulated in full)
    stopped_at_step: int | None = None


class SimulatorError(RuntimeError):
    """The simulator refused a hand or a trial; the message names the hand (and link)."""


def failed_trial(reason: str) -> TrialResult:
    """A trial the simulator could not run: a failure, with the reason for the row."""
    nan = float("nan")
    return TrialResult(False, nan, nan, nan, -1, 0.0, failure=reason)
