"""The run settings every learned method shares (:class:`RunConfig`), and the budget names.

A method's run config subclasses :class:`RunConfig`, redeclaring a field to change its default
and adding its own; the command line, ``to_dict`` (stored in every checkpoint) and the resume
check all read the fields, so there is no second list of them to keep in step. Torch-free.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from ggn_bench.errors import GGNError
from ggn_bench.hands.names import TRAINING_HANDS
from ggn_bench.ranges import Range

# the two network sizes every baseline has: a CPU budget (departures recorded) and upstream's
BUDGETS = ("cpu", "full")
# --max-minutes: 0 stops after one step (and saves)
MAX_MINUTES = Range(0, unit="minutes")
# settings that may change between the stretches of one resumed run: where, how fast, how often
RESUME_FREE = frozenset({"data", "out", "state_dir", "max_minutes", "device", "threads", "checkpoint_every",
                         "log_every", "init_from"})


def comma_list(text: str) -> tuple[str, ...]:
    """A command line's comma list (``"allegro, shadow,"``) as its non-empty, stripped items."""
    return tuple(item.strip() for item in text.split(",") if item.strip())


@dataclass(frozen=True)
class RunConfig:
    """One training run's shared settings (a method's subclass adds the rest)."""

    data: tuple[str, ...] = ("data/train",)  # grasp dataset folders or results runs
    hands: tuple[str, ...] = TRAINING_HANDS
    out: str = "runs/train"  # model.pt, log_summary.json, plots, caches
    state_dir: str | None = None  # resumable state kept here (committed) instead of in ``out``
    seed: int = 0
    val_objects: int = 8  # objects held out (all their grasps): held-out loss and best.pt
    max_minutes: float | None = None  # stop (and save) after this wall time; resume later
    threads: int = 1
    checkpoint_every: int = 250
    log_every: int = 10
    init_from: str | None = None  # warm start: this checkpoint's weights, fresh optimiser
    require_success: bool = True  # keep only grasps that passed the protocol
    max_penetration_mm: float = 5.0

    resume_free: ClassVar[frozenset[str]] = RESUME_FREE
    budget_aliases: ClassVar[dict[str, str]] = {}  # deprecated budget name -> its name now

    def __post_init__(self) -> None:
        MAX_MINUTES.check("--max-minutes", self.max_minutes)
        budget = getattr(self, "budget", None)
        if budget is None:
            return
        budget = self.budget_aliases.get(budget, budget)
        if budget not in BUDGETS:
            raise GGNError(f"--budget {self.budget!r}: choose one of {', '.join(BUDGETS)}")
        object.__setattr__(self, "budget", budget)

    @classmethod
    def from_cli(cls, *, data: Sequence[str] | None = None, hands: str | None = None,
                 **settings: Any) -> RunConfig:
        """Command-line values: a comma list of hands, paths; ``None`` keeps a field's default."""
        d = cls()
        paths = {k: os.fspath(v) for k, v in settings.items() if k in ("out", "state_dir", "init_from", "cache_dir")
                 and v is not None}
        return cls(data=tuple(data) if data else d.data,
                   hands=d.hands if hands is None else comma_list(hands),
                   **{k: v for k, v in settings.items() if v is not None} | paths)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def changed_settings(self, theirs: dict[str, Any]) -> list[str]:
        """The settings that differ from ``theirs`` (a checkpoint's) and may not for a resume."""
        ours, default = self.to_dict(), type(self)().to_dict()
        # a setting added after ``theirs`` was written ran as its default (the old behaviour)
        return sorted(k for k in ours if k not in self.resume_free and theirs.get(k, default[k]) != ours[k])
