"""Re-simulate a sample of a run's stored trials and compare them with what was stored.

A run's rows say what happened to each grasp; this checks that the same grasp under the
run's protocol, hand and object still gives the same outcome here (another machine, a newer
package, after a change to the simulator). Trials are drawn deterministically, so two
``verify`` calls on one run check the same trials.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.grasp import GraspBatch
from ggn_bench.sim.protocol import Protocol
from ggn_bench.store import load_meta, read_chunks

COMPARED = ("success", "final_displacement_m", "squeeze_displacement_m", "contact_links", "penetration_mm")
# Penetration comes from batched FK, whose last bits depend on the batch the trial was in.
TOLERANCE = {"penetration_mm": 1e-6}


@dataclass(frozen=True)
class TrialCheck:
    """One re-simulated trial: the stored and the new value of each compared field."""

    hand: str
    object: str
    grasp_index: int
    stored: dict[str, float]
    now: dict[str, float]

    @property
    def same_outcome(self) -> bool:
        return bool(self.stored["success"]) == bool(self.now["success"])

    @property
    def differing_fields(self) -> list[str]:
        return [k for k in COMPARED if not _same(self.stored[k], self.now[k], TOLERANCE.get(k, 0.0))]

    @property
    def identical(self) -> bool:
        """The same to the last bit (penetration: to ``TOLERANCE``)."""
        return not self.differing_fields

    @property
    def displacement_change_m(self) -> float:
        return abs(self.now["final_displacement_m"] - self.stored["final_displacement_m"])


@dataclass
class VerifyReport:
    run_dir: Path
    checks: list[TrialCheck] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # why a pair could not be checked

    @property
    def outcome_mismatches(self) -> list[TrialCheck]:
        return [c for c in self.checks if not c.same_outcome]

    @property
    def passed(self) -> bool:
        return bool(self.checks) and not self.outcome_mismatches

    def summary(self) -> str:
        n = len(self.checks)
        exact = sum(c.identical for c in self.checks)
        lines = [f"{self.run_dir}: re-simulated {n} trials of "
                 f"{len({(c.hand, c.object) for c in self.checks})} (hand, object) pairs"]
        if n:
            finite = [c.displacement_change_m for c in self.checks if math.isfinite(c.displacement_change_m)]
            lines.append(f"  same outcome: {n - len(self.outcome_mismatches)}/{n}; bit-identical: {exact}/{n}; "
                         f"largest displacement change: {max(finite, default=0.0) * 1000:.3g} mm")
        fields = sorted({k for c in self.checks for k in c.differing_fields})
        if fields:
            lines.append(f"  fields that differ in some trials: {', '.join(fields)}")
        for c in self.outcome_mismatches:
            lines.append(f"  DIFFERS {c.hand} x {c.object} #{c.grasp_index}: stored "
                         f"{_outcome(c.stored)}, now {_outcome(c.now)}")
        lines += [f"  skipped: {why}" for why in self.skipped]
        lines.append("PASSED" if self.passed else "FAILED" if n else "FAILED: nothing could be checked")
        return "\n".join(lines) + "\n"


def _same(a: float, b: float, tolerance: float = 0.0) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b or abs(a - b) <= tolerance


def _outcome(values: dict[str, float]) -> str:
    word = "success" if values["success"] else "failure"
    return f"{word} (moved {1000 * values['final_displacement_m']:.1f} mm)"


def sample_trials(rows: pd.DataFrame, pairs: int, per_pair: int, seed: int) -> pd.DataFrame:
    """``per_pair`` trials that ran of each of ``pairs`` (hand, object) pairs, drawn with ``seed``."""
    rows = rows[rows["failure"].isna()]
    keys = sorted(rows[["hand", "object"]].drop_duplicates().itertuples(index=False, name=None))
    rng = np.random.default_rng(seed)
    chosen = [keys[i] for i in sorted(rng.choice(len(keys), size=min(pairs, len(keys)), replace=False))]
    picked = []
    for hand, obj in chosen:
        pair = rows[(rows["hand"] == hand) & (rows["object"] == obj)].sort_values("grasp_index")
        idx = sorted(rng.choice(len(pair), size=min(per_pair, len(pair)), replace=False))
        picked.append(pair.iloc[idx])
    return pd.concat(picked) if picked else rows.iloc[:0]


def verify_run(run_dir: Path, *, pairs: int = 5, per_pair: int = 4, seed: int = 0,
               hand_source: Path | None = None, preset: str = "fast") -> VerifyReport:
    """Re-simulate :func:`sample_trials` of the run at ``run_dir`` with the run's protocol."""
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    meta = load_meta(run_dir)
    protocol = Protocol.from_dict(meta.protocol)
    if protocol.hash != meta.protocol_hash:
        raise GGNError(f"{run_dir}/meta.json: its protocol hashes to {protocol.hash}, not the recorded "
                       f"{meta.protocol_hash} (edited by hand?)")
    report = VerifyReport(Path(run_dir))
    sample = sample_trials(read_chunks(run_dir), pairs, per_pair, seed)
    for (hand_name, obj_name), rows in sample.groupby(["hand", "object"], sort=True):
        hand = load_hand(hand_name, hand_source)
        if (rows["hand_hash"] != hand.spec.content_hash()).any():
            report.skipped.append(f"{hand_name} x {obj_name}: the hand changed since the run (hand hash differs)")
            continue
        obj = load_object(obj_name, preset=preset)
        if (rows["object_hash"] != obj.asset_hash).any():
            report.skipped.append(f"{hand_name} x {obj_name}: the object was processed differently "
                                  f"(object hash differs; was the run made with another --preset?)")
            continue
        batch = GraspBatch(hand_name, np.stack(rows["palm_pose"].map(np.asarray)), np.stack(rows["q"].map(np.asarray)))
        results = GraspEvaluator(hand, obj, protocol).run(batch.q, batch.root_poses(hand))
        for (_, row), result in zip(rows.iterrows(), results, strict=True):
            report.checks.append(TrialCheck(
                hand_name, obj_name, int(row["grasp_index"]),
                stored={k: row[k] for k in COMPARED},
                now={k: getattr(result, k) for k in COMPARED},
            ))
    return report
