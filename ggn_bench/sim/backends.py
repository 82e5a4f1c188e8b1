"""The simulator backends by name, and the one factory every caller builds its evaluator with.

``run``, ``verify`` and synthesis all call :func:`make_evaluator`, so a backend is added here
once. Importing this module imports no simulator: each backend's module is imported when one
of its evaluators is built (ManiSkill3's raises a GGNError naming the extra to install).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ggn_bench.errors import GGNError

if TYPE_CHECKING:
    from ggn_bench.hands.model import HandModel
    from ggn_bench.sim.protocol import Protocol
    from ggn_bench.sim.trial import SimObject

# name -> what it is (``--sim-backend``'s help and errors list these)
SIM_BACKENDS = {
    "sapien": "SAPIEN 3 on the CPU, one fresh scene per trial (sim/sapien_eval.py)",
    "maniskill": "ManiSkill3, its CPU backend here, one environment per process (sim/maniskill_eval.py)",
}
DEFAULT_SIM_BACKEND = "sapien"


def check_backend(name: str) -> str:
    if name not in SIM_BACKENDS:
        raise GGNError(f"--sim-backend '{name}': choose one of {', '.join(SIM_BACKENDS)}")
    return name


def make_evaluator(backend: str, hand: HandModel, obj: SimObject, protocol: Protocol):
    """The evaluator of ``backend`` for one (hand, object): ``run(q, root_T, give_up_beyond_m)``
    returns one :class:`~ggn_bench.sim.trial.TrialResult` per grasp."""
    if check_backend(backend) == "maniskill":
        from ggn_bench.sim.maniskill_eval import ManiSkillEvaluator

        return ManiSkillEvaluator(hand, obj, protocol)
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    return GraspEvaluator(hand, obj, protocol)
