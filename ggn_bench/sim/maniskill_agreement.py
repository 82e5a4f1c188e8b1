"""Do the SAPIEN evaluator and the ManiSkill3 backend agree? The figures of docs/maniskill.md.

A trial agrees when both backends give the same outcome. Per hand, the two success rates must
also agree within the tolerance of ``ggn-bench check``: neither backend's rate is significantly
below the other's (``stats.drop_test``, one-sided, at ``alpha``). Trials that disagree are
reported by how far their displacements were from the success threshold: a disagreement of a
trial 1 mm from the threshold is the simulators' last bits, one of a trial 10 cm away is a bug.
Free of ManiSkill3 and SAPIEN, so it can summarise stored figures anywhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from ggn_bench.stats import drop_test

NEAR_MM = (1.0, 5.0, 20.0)  # the distances from the threshold that the summary counts within


@dataclass(frozen=True)
class PairedTrial:
    """One grasp simulated by both backends."""

    method: str
    hand: str
    object: str
    grasp_index: int
    sapien_success: bool
    sapien_displacement_m: float
    maniskill_success: bool
    maniskill_displacement_m: float
    sapien_failure: str | None = None
    maniskill_failure: str | None = None

    @property
    def agrees(self) -> bool:
        return self.sapien_success == self.maniskill_success

    def threshold_distance_mm(self, threshold_m: float) -> float:
        """How close the nearer of the two displacements came to the threshold (mm)."""
        d = [abs(x - threshold_m) * 1000.0 for x in (self.sapien_displacement_m, self.maniskill_displacement_m)
             if x == x]
        return min(d) if d else float("nan")


@dataclass(frozen=True)
class HandAgreement:
    hand: str
    trials: int
    sapien_successes: int
    maniskill_successes: int
    p_maniskill_lower: float  # one-sided drop_test p-values, as ggn-bench check computes them
    p_sapien_lower: float
    within_tolerance: bool


@dataclass(frozen=True)
class Agreement:
    trials: int
    agreeing: int
    threshold_m: float
    alpha: float
    hands: list[HandAgreement]
    disagreeing: list[PairedTrial]

    @property
    def fraction(self) -> float:
        return self.agreeing / self.trials if self.trials else float("nan")

    @property
    def rates_agree(self) -> bool:
        return all(h.within_tolerance for h in self.hands)

    def to_dict(self) -> dict[str, Any]:
        return {"trials": self.trials, "agreeing": self.agreeing, "fraction": self.fraction,
                "threshold_m": self.threshold_m, "alpha": self.alpha, "rates_agree": self.rates_agree,
                "hands": [asdict(h) for h in self.hands],
                "disagreeing": [{**asdict(t), "threshold_distance_mm": t.threshold_distance_mm(self.threshold_m)}
                                for t in self.disagreeing]}


def agreement(trials: Sequence[PairedTrial], threshold_m: float, alpha: float = 0.01) -> Agreement:
    """Outcome agreement, per-hand rates with the check's tolerance, and the disagreeing trials
    (nearest the threshold first)."""
    hands = []
    for hand in sorted({t.hand for t in trials}):
        rows = [t for t in trials if t.hand == hand]
        n, ks, km = len(rows), sum(t.sapien_success for t in rows), sum(t.maniskill_success for t in rows)
        p_m, p_s = drop_test(ks, n, km, n).p_value, drop_test(km, n, ks, n).p_value
        hands.append(HandAgreement(hand, n, ks, km, p_m, p_s, p_m >= alpha and p_s >= alpha))
    wrong = sorted((t for t in trials if not t.agrees), key=lambda t: t.threshold_distance_mm(threshold_m))
    return Agreement(len(trials), sum(t.agrees for t in trials), threshold_m, alpha, hands, wrong)


def summary_markdown(a: Agreement) -> str:
    """The figures as Markdown: agreement, per hand, and the disagreements by threshold distance."""
    lines = [f"Outcomes agree in {a.agreeing} of {a.trials} trials ({100 * a.fraction:.1f} %).", "",
             "| hand | trials | SAPIEN success | ManiSkill3 success | p (ManiSkill3 lower) | p (SAPIEN lower) "
             "| within check tolerance |",
             "|---|---|---|---|---|---|---|"]
    for h in a.hands:
        lines.append(f"| {h.hand} | {h.trials} | {100 * h.sapien_successes / h.trials:.1f} % | "
                     f"{100 * h.maniskill_successes / h.trials:.1f} % | {h.p_maniskill_lower:.3g} | "
                     f"{h.p_sapien_lower:.3g} | {'yes' if h.within_tolerance else 'NO'} |")
    dist = [t.threshold_distance_mm(a.threshold_m) for t in a.disagreeing]
    near = ", ".join(f"{sum(d <= mm for d in dist)} within {mm:g} mm" for mm in NEAR_MM)
    lines += ["", f"{len(a.disagreeing)} disagreeing trials ({near} of the {1000 * a.threshold_m:g} mm threshold)."]
    if a.disagreeing:
        lines += ["", "| method | hand | object | grasp | SAPIEN mm | ManiSkill3 mm | nearer to threshold (mm) |",
                  "|---|---|---|---|---|---|---|"]
        for t in a.disagreeing:
            lines.append(f"| {t.method} | {t.hand} | {t.object} | {t.grasp_index} | "
                         f"{1000 * t.sapien_displacement_m:.2f} | "
                         f"{1000 * t.maniskill_displacement_m:.2f} | {t.threshold_distance_mm(a.threshold_m):.2f} |")
    return "\n".join(lines) + "\n"
