"""Regression check: has the success rate dropped against a committed reference run?

Runs are matched between the two sides by method name and options (``RunMeta.method`` and
``RunMeta.options``): those define what a row of Table I is, while a new method version,
protocol, seed or grasp count is exactly the kind of change the check exists to judge, so
those differences are reported as notes rather than preventing the comparison. Two runs
with the same method and options on one side are ambiguous and refused.

For every matched method and hand, the success rate over the objects present on both sides
is tested with :func:`ggn_bench.stats.drop_test` (one-sided, "current is lower"); a drop is
flagged when p < alpha. The same test per (method, hand, object) is Holm-Bonferroni
corrected across the objects of that method and hand. A method, hand or object that the
reference has and the current run lacks fails the check; one only the current run has is
a note. Significant rises are listed too, but never fail.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.hands.names import hand_sort_key
from ggn_bench.report.frame import refuse_duplicate_trials, refuse_mixed_backends, success_flags
from ggn_bench.report.labels import method_label
from ggn_bench.report.table import format_rate
from ggn_bench.stats import drop_test, holm_adjust
from ggn_bench.store import RunMeta, load_results

Counts = tuple[int, int]  # (successes, trials)
MethodKey = tuple[str, str]  # (method, options as canonical JSON)


@dataclass(frozen=True)
class Comparison:
    """One tested cell: a (method, hand) over common objects, or one (method, hand, object)."""

    method: str
    hand: str
    object: str | None  # None: the whole hand
    reference: Counts
    current: Counts
    p_drop: float  # one-sided p-value of "current is lower"
    p_drop_adjusted: float  # Holm-adjusted across objects for object cells; = p_drop for hands
    p_rise: float
    p_rise_adjusted: float
    test: str
    dropped: bool
    rose: bool

    @property
    def name(self) -> str:
        return " / ".join(x for x in (self.method, self.hand, self.object) if x)


@dataclass(frozen=True)
class CheckResult:
    """Outcome of :func:`check_against_reference`; ``summary()`` is what the CLI prints."""

    passed: bool
    alpha: float
    comparisons: list[Comparison]
    missing: list[str]  # in the reference, not in the current run: fails the check
    extra: list[str]  # in the current run only: a note
    notes: list[str] = field(default_factory=list)
    current: list[str] = field(default_factory=list)
    reference: list[str] = field(default_factory=list)

    @property
    def drops(self) -> list[Comparison]:
        return [c for c in self.comparisons if c.dropped]

    @property
    def rises(self) -> list[Comparison]:
        return [c for c in self.comparisons if c.rose]

    def summary(self) -> str:
        return _summary(self)


@dataclass
class _Side:
    """One run of one side, reduced to success counts per (hand, object)."""

    label: str
    meta: RunMeta
    counts: dict[tuple[str, str], Counts]


def check_against_reference(
    current_dirs: Sequence[Path], reference_dirs: Sequence[Path], alpha: float = 0.01,
    mix_backends: bool = False,
) -> CheckResult:
    """Compare success rates of the runs under ``current_dirs`` with those under ``reference_dirs``.

    Runs of different simulator backends are refused unless ``mix_backends`` (then a note)."""
    if not 0.0 < alpha < 1.0:
        raise GGNError(f"alpha={alpha}: must be between 0 and 1")
    cur = _load_side(current_dirs)
    ref = _load_side(reference_dirs)
    comparisons: list[Comparison] = []
    missing, extra, notes = [], [], []
    both = {f"{side} {s.label}": s.meta for side, d in (("current", cur), ("reference", ref)) for s in d.values()}
    if not mix_backends:
        refuse_mixed_backends(both, "check")
    elif len({m.sim_backend for m in both.values()}) > 1:
        notes.append("runs of different simulator backends compared (--mix-backends): "
                     + ", ".join(f"{k}: {m.sim_backend}" for k, m in sorted(both.items())))
    for key in sorted(ref.keys() - cur.keys()):
        missing.append(f"{ref[key].label}: the whole method (reference has {len(ref[key].counts)} hand-object pairs)")
    for key in sorted(cur.keys() - ref.keys()):
        extra.append(f"{cur[key].label}: the whole method (no reference run)")
    for key in sorted(ref.keys() & cur.keys()):
        notes += _meta_notes(ref[key], cur[key])
        c, m, e = _compare_method(ref[key], cur[key], alpha)
        comparisons += c
        missing += m
        extra += e
    passed = not missing and not any(c.dropped for c in comparisons)
    return CheckResult(passed, alpha, comparisons, missing, extra, notes,
                       [str(p) for p in current_dirs], [str(p) for p in reference_dirs])


def _method_key(meta: RunMeta) -> MethodKey:
    return (meta.method, json.dumps(meta.options, sort_keys=True))


def _load_side(dirs: Sequence[Path]) -> dict[MethodKey, _Side]:
    df, metas = load_results([Path(d) for d in dirs])
    where = ", ".join(str(d) for d in dirs)
    if not metas:
        raise GGNError(f"{where}: no results runs found")
    refuse_duplicate_trials(df)
    df = df.assign(ok=success_flags(df))
    sides: dict[MethodKey, _Side] = {}
    folders: dict[MethodKey, str] = {}
    for folder, meta in sorted(metas.items()):
        key = _method_key(meta)
        if key in sides:
            raise GGNError(f"{where}: runs {folders[key]} and {folder} both have method "
                           f"{method_label(meta)}; pass one run folder per method")
        rows = df[df["run_id"].isin({folder, meta.run_id})]
        sides[key] = _Side(method_label(meta), meta, _pair_counts(rows))
        folders[key] = folder
    return sides


def _pair_counts(rows: pd.DataFrame) -> dict[tuple[str, str], Counts]:
    agg = rows.groupby(["hand", "object"])["ok"].agg(["sum", "size"])
    return {(str(h), str(o)): (int(s), int(n)) for (h, o), s, n in zip(agg.index, agg["sum"], agg["size"], strict=True)}


def _meta_notes(ref: _Side, cur: _Side) -> list[str]:
    fields = ("method_version", "protocol_hash", "seed", "grasps")
    return [f"{cur.label}: {f} differs (reference {getattr(ref.meta, f)!r}, current {getattr(cur.meta, f)!r})"
            for f in fields if getattr(ref.meta, f) != getattr(cur.meta, f)]


def _by_hand(counts: Mapping[tuple[str, str], Counts]) -> dict[str, dict[str, Counts]]:
    out: dict[str, dict[str, Counts]] = {}
    for (hand, obj), c in counts.items():
        out.setdefault(hand, {})[obj] = c
    return out


def _compare_method(ref: _Side, cur: _Side, alpha: float) -> tuple[list[Comparison], list[str], list[str]]:
    ref_h, cur_h = _by_hand(ref.counts), _by_hand(cur.counts)
    comparisons, missing, extra = [], [], []
    for hand in sorted(ref_h.keys() - cur_h.keys(), key=hand_sort_key):
        missing.append(f"{ref.label} / {hand}: reference {format_rate(*_total(ref_h[hand].values()))}")
    for hand in sorted(cur_h.keys() - ref_h.keys(), key=hand_sort_key):
        extra.append(f"{cur.label} / {hand}: current {format_rate(*_total(cur_h[hand].values()))}")
    for hand in sorted(ref_h.keys() & cur_h.keys(), key=hand_sort_key):
        r, c = ref_h[hand], cur_h[hand]
        missing += [f"{ref.label} / {hand} / {o}: reference {format_rate(*r[o])}" for o in sorted(r.keys() - c.keys())]
        extra += [f"{cur.label} / {hand} / {o}: current {format_rate(*c[o])}" for o in sorted(c.keys() - r.keys())]
        common = sorted(r.keys() & c.keys())
        comparisons.append(_hand_comparison(cur.label, hand, r, c, common, alpha))
        comparisons += _object_comparisons(cur.label, hand, r, c, common, alpha)
    return comparisons, missing, extra


def _total(counts: Iterable[Counts]) -> Counts:
    pairs = list(counts)
    return (sum(k for k, _ in pairs), sum(n for _, n in pairs))


def _hand_comparison(label: str, hand: str, r: Mapping[str, Counts], c: Mapping[str, Counts],
                     common: list[str], alpha: float) -> Comparison:
    ref_c, cur_c = _total(r[o] for o in common), _total(c[o] for o in common)
    drop, rise = drop_test(*ref_c, *cur_c), drop_test(*cur_c, *ref_c)
    return Comparison(label, hand, None, ref_c, cur_c, drop.p_value, drop.p_value, rise.p_value,
                      rise.p_value, drop.test, drop.p_value < alpha, rise.p_value < alpha)


def _object_comparisons(label: str, hand: str, r: Mapping[str, Counts], c: Mapping[str, Counts],
                        common: list[str], alpha: float) -> list[Comparison]:
    drops = [drop_test(*r[o], *c[o]) for o in common]
    rises = [drop_test(*c[o], *r[o]) for o in common]
    drop_adj = holm_adjust([d.p_value for d in drops])
    rise_adj = holm_adjust([d.p_value for d in rises])
    return [Comparison(label, hand, o, r[o], c[o], d.p_value, da, u.p_value, ua, d.test, da < alpha, ua < alpha)
            for o, d, da, u, ua in zip(common, drops, drop_adj, rises, rise_adj, strict=True)]


# --------------------------------------------------------------------------------------------
# summary


def _p(x: float) -> str:
    return f"{x:.3g}"


def _line(c: Comparison, rise: bool = False) -> str:
    p, adj = (c.p_rise, c.p_rise_adjusted) if rise else (c.p_drop, c.p_drop_adjusted)
    holm = f", Holm {_p(adj)}" if c.object is not None else ""
    return (f"  {c.name}: {format_rate(*c.reference)} -> {format_rate(*c.current)}"
            f"  p = {_p(p)}{holm} ({c.test})")


def _summary(res: CheckResult) -> str:
    hands = [c for c in res.comparisons if c.object is None]
    objects = [c for c in res.comparisons if c.object is not None]
    lines = [
        f"check: {'PASSED' if res.passed else 'FAILED'}  (alpha = {res.alpha:g}; one-sided test that "
        "the current success rate is lower than the reference)",
        f"  current: {', '.join(res.current)}   reference: {', '.join(res.reference)}",
        f"  compared {len(hands)} method-hand pairs and {len(objects)} method-hand-object pairs",
        "",
        "Per hand (rates over the objects present on both sides):",
    ]
    for c in hands:
        mark = "  DROP" if c.dropped else ("  rise" if c.rose else "")
        lines.append(_line(c) + mark)
    sections = [
        ("Drops per object (Holm-adjusted across the objects of each method and hand):",
         [_line(c) for c in objects if c.dropped]),
        ("Rises per object (not a failure):", [_line(c, rise=True) for c in objects if c.rose]),
        ("Missing in current (fails the check):", [f"  {m}" for m in res.missing]),
        ("Only in current (not compared):", [f"  {e}" for e in res.extra]),
        ("Notes:", [f"  {n}" for n in res.notes]),
    ]
    for heading, body in sections:
        if body:
            lines += ["", heading, *body]
    return "\n".join(lines) + "\n"
