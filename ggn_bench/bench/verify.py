"""Re-simulate a sample of a run's stored trials and compare them with what was stored.

A run's rows say what happened to each grasp; this checks that the same grasp under the
run's protocol, hand and object still gives the same outcome here. Trials are drawn
deterministically, so two ``verify`` calls on one run check the same trials.

Two checks, chosen by where the run was made (``machine.same_machine`` on its meta.json):

* **bitwise**, on the machine that made the run (same CPU and simulator stack): every compared
  field must come back to the last bit. Anything else is a real change.
* **statistical**, elsewhere. PhysX's last bits are the CPU's own and a grasp's outcome is
  chaotic (a 1 um shift of the palm changes the outcome of 14-16 % of trials), so some
  outcomes differ on another machine. A trial is *borderline* when its displacement is within
  ``margin_m`` of the success threshold (stored or now), or when ``jitter`` copies of it with
  the palm moved by ``jitter_m`` do not all give the outcome it gives here. The check fails
  when a non-borderline trial changes outcome more often than chance allows
  (``UNEXPLAINED_FLIP_RATE``, binomial test), or when the sample's success rate differs from
  the stored one by more than ``check``'s test allows (two-sided, ``alpha``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ggn_bench.bench.provenance import machine_facts, same_machine
from ggn_bench.errors import GGNError
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.sim.protocol import Protocol
from ggn_bench.stats import drop_test
from ggn_bench.store import load_meta, read_chunks

COMPARED = ("success", "final_displacement_m", "squeeze_displacement_m", "contact_links", "penetration_mm")
# Penetration comes from batched FK, whose last bits depend on the batch the trial was in.
TOLERANCE = {"penetration_mm": 1e-6}
MODES = ("auto", "bitwise", "statistical")
MARGIN_M = 0.005  # displacements within 5 mm of the threshold are borderline
JITTER_M = 1e-6  # palm shift of the jittered copies: far below any physical meaning
JITTER_COPIES = 4
# Share of non-borderline trials that still changed outcome between two machines: 1 of 234
# (heuristic-smoke) and 1 of 240 (graspgraphnet-smoke), every trial of the committed reference
# runs re-simulated on a second machine (docs/reproducibility.md); 0.4 %, allowed five times
# over. More flips than this explains is a real disagreement.
UNEXPLAINED_FLIP_RATE = 0.02


@dataclass(frozen=True)
class TrialCheck:
    """One re-simulated trial: the stored and the new value of each compared field."""

    hand: str
    object: str
    grasp_index: int
    stored: dict[str, float]
    now: dict[str, float]
    jittered: tuple[float, ...] = ()  # final displacements of the jittered copies (statistical mode)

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

    def borderline(self, threshold_m: float, margin_m: float) -> bool:
        """Near the threshold, or an outcome that a ``JITTER_M`` shift of the palm changes here."""
        moved = (float(v["final_displacement_m"]) for v in (self.stored, self.now))
        near = any(math.isfinite(d) and abs(d - threshold_m) <= margin_m for d in moved)
        unstable = any((d <= threshold_m) != bool(self.now["success"]) for d in self.jittered)
        return near or unstable


@dataclass
class VerifyReport:
    run_dir: Path
    mode: str = "bitwise"  # the check applied: bitwise or statistical
    why_mode: str = ""
    threshold_m: float = 0.02
    margin_m: float = MARGIN_M
    alpha: float = 0.01
    checks: list[TrialCheck] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # why a pair could not be checked

    @property
    def outcome_mismatches(self) -> list[TrialCheck]:
        return [c for c in self.checks if not c.same_outcome]

    @property
    def borderline(self) -> list[TrialCheck]:
        return [c for c in self.checks if c.borderline(self.threshold_m, self.margin_m)]

    @property
    def unexplained_flips(self) -> list[TrialCheck]:
        """Outcome changes of trials that are not borderline."""
        return [c for c in self.outcome_mismatches if not c.borderline(self.threshold_m, self.margin_m)]

    @property
    def p_flips(self) -> float:
        """P(at least this many unexplained flips | chaos alone), binomial over the stable trials."""
        from scipy.stats import binom

        stable = len(self.checks) - len(self.borderline)
        k = len(self.unexplained_flips)
        return 1.0 if k == 0 else float(binom.sf(k - 1, max(stable, k), UNEXPLAINED_FLIP_RATE))

    @property
    def p_rate(self) -> float:
        """Two-sided p-value that the re-simulated success rate differs from the stored one."""
        n = len(self.checks)
        k0 = sum(bool(c.stored["success"]) for c in self.checks)
        k1 = sum(bool(c.now["success"]) for c in self.checks)
        return min(1.0, 2 * min(drop_test(k0, n, k1, n).p_value, drop_test(k1, n, k0, n).p_value))

    @property
    def passed(self) -> bool:
        if not self.checks:
            return False
        if self.mode == "bitwise":
            return all(c.identical for c in self.checks)
        return self.p_flips >= self.alpha and self.p_rate >= self.alpha

    def summary(self) -> str:
        n = len(self.checks)
        exact = sum(c.identical for c in self.checks)
        lines = [f"{self.run_dir}: re-simulated {n} trials of "
                 f"{len({(c.hand, c.object) for c in self.checks})} (hand, object) pairs",
                 f"  check: {self.mode} ({self.why_mode})"]
        if n:
            finite = [c.displacement_change_m for c in self.checks if math.isfinite(c.displacement_change_m)]
            k0 = sum(bool(c.stored["success"]) for c in self.checks)
            k1 = sum(bool(c.now["success"]) for c in self.checks)
            lines.append(f"  same outcome: {n - len(self.outcome_mismatches)}/{n}; bit-identical: {exact}/{n}; "
                         f"largest displacement change: {max(finite, default=0.0) * 1000:.3g} mm")
            if self.mode == "statistical":
                lines.append(f"  borderline: {len(self.borderline)}/{n} (within {self.margin_m * 1000:g} mm of the "
                             f"{self.threshold_m * 1000:g} mm threshold, "
                             f"or changed by a {JITTER_M * 1e6:g} um palm shift); "
                             f"outcome changes outside them: {len(self.unexplained_flips)} (p = {self.p_flips:.3g})")
                lines.append(f"  success: stored {k0}/{n}, now {k1}/{n} (two-sided p = {self.p_rate:.3g}, "
                             f"alpha {self.alpha:g})")
        fields = sorted({k for c in self.checks for k in c.differing_fields})
        if fields:
            lines.append(f"  fields that differ in some trials: {', '.join(fields)}")
        for c in self.outcome_mismatches:
            tag = "" if self.mode == "bitwise" else (
                " (borderline)" if c.borderline(self.threshold_m, self.margin_m) else " (NOT borderline)")
            lines.append(f"  DIFFERS {c.hand} x {c.object} #{c.grasp_index}: stored "
                         f"{_outcome(c.stored)}, now {_outcome(c.now)}{tag}")
        if self.mode == "bitwise":
            for c in self.checks:
                if c.same_outcome and not c.identical:
                    lines.append(f"  NOT BIT-IDENTICAL {c.hand} x {c.object} #{c.grasp_index}: "
                                 f"{', '.join(c.differing_fields)}")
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


def choose_mode(mode: str, recorded_machine: dict) -> tuple[str, str]:
    """(bitwise | statistical, why) for ``--mode``; ``auto`` compares the machine facts."""
    if mode not in MODES:
        raise GGNError(f"--mode '{mode}': choose one of {', '.join(MODES)}")
    if mode != "auto":
        return mode, "as asked"
    if same_machine(recorded_machine):
        return "bitwise", "the run was made on this machine"
    here = machine_facts()
    theirs = recorded_machine.get("cpu_model_name") or "a machine that recorded no CPU facts"
    return "statistical", f"the run was made on {theirs}, this is {here.get('cpu_model_name') or 'unknown'}"


def jittered_roots(root_T: np.ndarray, copies: int, jitter_m: float, seed: int) -> list[np.ndarray]:
    """``copies`` versions of the root poses, each translated by ``jitter_m`` in a random direction."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(copies):
        d = rng.normal(size=(len(root_T), 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        moved = root_T.copy()
        moved[:, :3, 3] += jitter_m * d
        out.append(moved)
    return out


def verify_run(run_dir: Path, *, pairs: int = 5, per_pair: int = 4, seed: int = 0,
               hand_source: Path | None = None, preset: str | None = None, mode: str = "auto",
               margin_m: float = MARGIN_M, jitter: int = JITTER_COPIES, alpha: float = 0.01) -> VerifyReport:
    """Re-simulate :func:`sample_trials` of the run at ``run_dir`` with the run's protocol and
    simulator backend.

    The object preset, scale and hand source are the run's own (from meta.json) unless given."""
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object, object_args
    from ggn_bench.sim.backends import make_evaluator

    meta = load_meta(run_dir)
    protocol = Protocol.from_dict(meta.protocol)
    if protocol.hash != meta.protocol_hash:
        raise GGNError(f"{run_dir}/meta.json: its protocol hashes to {protocol.hash}, not the recorded "
                       f"{meta.protocol_hash} (edited by hand?)")
    chosen, why = choose_mode(mode, meta.machine)
    if hand_source is None and meta.hand_source is not None:
        hand_source = Path(meta.hand_source)
    preset = preset or meta.object_preset
    report = VerifyReport(Path(run_dir), chosen, why, protocol.threshold_m, margin_m, alpha)
    sample = sample_trials(read_chunks(run_dir, meta.protocol_hash), pairs, per_pair, seed)
    for (hand_name, obj_name), rows in sample.groupby(["hand", "object"], sort=True):
        hand = load_hand(hand_name, hand_source)
        if (rows["hand_hash"] != hand.spec.content_hash()).any():
            report.skipped.append(f"{hand_name} x {obj_name}: the hand changed since the run (hand hash differs)")
            continue
        obj = load_object(obj_name, **object_args(preset, meta.object_scale, obj_name))
        if (rows["object_hash"] != obj.asset_hash).any():
            report.skipped.append(f"{hand_name} x {obj_name}: the object was processed differently "
                                  f"(object hash differs; was the run made with another --preset?)")
            continue
        batch = GraspBatch(hand_name, np.stack(rows["palm_pose"].map(np.asarray)), np.stack(rows["q"].map(np.asarray)))
        root_T = batch.root_poses(hand)
        evaluator = make_evaluator(meta.sim_backend, hand, obj, protocol)  # the simulator that made the run
        results = evaluator.run(batch.q, root_T)
        jittered: list[list[float]] = [[] for _ in results]
        if chosen == "statistical":
            for moved in jittered_roots(root_T, jitter, JITTER_M, seed):
                for i, r in enumerate(evaluator.run(batch.q, moved)):
                    jittered[i].append(r.final_displacement_m)
        for (_, row), result, jit in zip(rows.iterrows(), results, jittered, strict=True):
            report.checks.append(TrialCheck(
                hand_name, obj_name, int(row["grasp_index"]),
                stored={k: row[k] for k in COMPARED},
                now={k: getattr(result, k) for k in COMPARED},
                jittered=tuple(jit),
            ))
    return report
