"""The paper's tables, built from the results store and rendered to Markdown, LaTeX, CSV, JSON, HTML.

Everything here reads the ``(DataFrame, {run_id: RunMeta})`` pair that
:func:`ggn_bench.store.load_results` returns and nothing else, so a table can always be
rebuilt from committed results without hands, objects, simulators or generators.

Tables are plain :class:`Table` values (title, columns, rows of strings, notes); each output
format is one function in :data:`RENDERERS`, so adding a table or a format touches one place.

Counting rule used everywhere: a trial with a non-null ``failure`` (generator raised, NaN
grasp, timeout) counts as a failure, whatever its ``success`` column says.
"""

from __future__ import annotations

import csv
import dataclasses
import html
import io
import json
import math
import re
from collections import Counter, defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ggn_bench.diversity import grasp_diversity
from ggn_bench.errors import GGNError
from ggn_bench.stats import (
    bootstrap_difference_interval,
    bootstrap_mean_rate_interval,
    bootstrap_rate_interval,
    wilson_interval,
)
from ggn_bench.store import RunMeta

PENETRATION_LIMIT_MM = 5.0
BASE_HAND_ORDER = ("barrett", "allegro", "shadow", "leap")
MISSING = "-"
TOP_FAILURE_REASONS = 5


@dataclass(frozen=True)
class Table:
    """One table, already formatted: every renderer prints these strings as they are."""

    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    key_columns: int = 1  # leading columns that name the row (left-aligned)

    def as_dict(self) -> dict[str, object]:
        return {"title": self.title, "columns": self.columns, "rows": self.rows, "notes": self.notes}


# --------------------------------------------------------------------------------------------
# names


def base_hand(hand: str) -> str:
    """``allegro_wo_f2`` -> ``allegro``; a base hand is its own base."""
    return hand.split("_wo_", 1)[0]


def is_ablated(hand: str) -> bool:
    return "_wo_" in hand


def hand_sort_key(hand: str) -> tuple[int, str, int, int, str]:
    """Paper order: barrett, allegro, shadow, leap, then others; each base before its variants."""
    base = base_hand(hand)
    rank = BASE_HAND_ORDER.index(base) if base in BASE_HAND_ORDER else len(BASE_HAND_ORDER)
    suffix = hand[len(base):]
    finger = re.fullmatch(r"_wo_f(\d+)", suffix)
    return (rank, base, 1 if suffix else 0, int(finger.group(1)) if finger else -1, suffix)


def options_text(options: Mapping[str, object]) -> str:
    """A run's generator options as one line, ``key=json`` sorted by key ("" for none)."""
    return ", ".join(f"{k}={json.dumps(v, sort_keys=True)}" for k, v in sorted(options.items()))


def method_label(meta: RunMeta) -> str:
    """``method [key=value, ...]``: a run named by what defines its row (options only if any)."""
    return f"{meta.method} [{options_text(meta.options)}]" if meta.options else meta.method


# What tells apart two runs of one method, in the order it is shown in their labels, and
# whether only the runs that differ from most say it: a version is named only where it is not
# the one most runs share (another checkpoint, say), so a K sweep reads "steps=2", not
# "1+e0de446cba07, steps=2".
_DISTINGUISHERS: tuple[tuple[Callable[[RunMeta], str], bool], ...] = (
    (lambda m: m.method_version, True),
    (lambda m: options_text(m.options) or "default options", False),
    (lambda m: f"seed {m.seed}", False),
    (lambda m: f"{m.grasps} grasps", False),
    (lambda m: f"protocol {m.protocol_hash}", False),
)


def _most_common(values: Sequence[str]) -> str | None:
    """The value more runs share than any other, or ``None`` on a tie."""
    ranked = Counter(values).most_common(2)
    return ranked[0][0] if len(ranked) == 1 or ranked[0][1] > ranked[1][1] else None


def run_labels(metas: Mapping[str, RunMeta]) -> dict[str, str]:
    """Row label per run: the method name, plus what differs when two runs share a method."""
    by_method: dict[str, list[str]] = defaultdict(list)
    for rid in sorted(metas):
        by_method[metas[rid].method].append(rid)
    labels: dict[str, str] = {}
    for method, rids in by_method.items():
        parts: dict[str, list[str]] = {rid: [] for rid in rids}
        for describe, odd_ones_only in _DISTINGUISHERS if len(rids) > 1 else ():
            values = {rid: describe(metas[rid]) for rid in rids}
            if len(set(values.values())) > 1:
                usual = _most_common(list(values.values())) if odd_ones_only else None
                for rid in rids:
                    if values[rid] != usual:
                        parts[rid].append(values[rid])
        for rid in rids:
            labels[rid] = f"{method} [{', '.join(parts[rid])}]" if parts[rid] else method
    seen: dict[str, int] = defaultdict(int)
    for label in labels.values():
        seen[label] += 1
    return {rid: (f"{lab} ({rid})" if seen[lab] > 1 else lab) for rid, lab in labels.items()}


# --------------------------------------------------------------------------------------------
# trials


def trials_frame(df: pd.DataFrame, metas: Mapping[str, RunMeta]) -> pd.DataFrame:
    """Trial rows with ``label`` (the table row they belong to) and ``ok`` (failures count False).

    Rows are tied to their run by the ``run_id`` column, which is looked up both as a folder
    name and as the id the metadata hashes to, so a renamed run folder still reports.
    """
    refuse_duplicate_trials(df)
    by_folder = run_labels(metas)
    lookup = dict(by_folder)
    lookup.update({metas[rid].run_id: lab for rid, lab in by_folder.items()})
    defaults = {rid: not metas[rid].options for rid in by_folder}
    defaults.update({metas[rid].run_id: flag for rid, flag in defaults.items()})
    ran = df["failure"].isna()
    return pd.DataFrame(
        {
            "label": df["run_id"].map(lookup).fillna(df["method"]).astype(str),
            "method": df["method"].astype(str),
            "default_options": df["run_id"].map(defaults).fillna(False).astype(bool),
            "hand": df["hand"].astype(str),
            "object": df["object"].astype(str),
            "ok": success_flags(df),
            "ran": ran,
            "penetration_mm": pd.to_numeric(df["penetration_mm"]),
            "seconds_per_grasp": pd.to_numeric(df["seconds_per_grasp"]),
            "failure": df["failure"],
            "palm_pose": df["palm_pose"],
            "q": df["q"],
        }
    )


def success_flags(df: pd.DataFrame) -> pd.Series:
    """Per trial: it ran (no ``failure``) and succeeded. The one counting rule of report and check."""
    return df["success"].fillna(False).astype(bool) & df["failure"].isna()


def refuse_duplicate_trials(df: pd.DataFrame) -> None:
    dup = df.duplicated(["run_id", "hand", "object", "grasp_index"])
    if dup.any():
        rid = df.loc[dup, "run_id"].iloc[0]
        raise GGNError(f"{rid}: the same trials appear twice (was one run given twice?)")


def _with_penetration_limit(tr: pd.DataFrame) -> pd.DataFrame:
    """Success redefined as success AND penetration <= limit (unknown penetration fails)."""
    out = tr.copy()
    out["ok"] = tr["ok"] & (tr["penetration_mm"] <= PENETRATION_LIMIT_MM)
    return out


def _counts(tr: pd.DataFrame, keys: list[str]) -> dict[tuple[str, ...], tuple[int, int]]:
    """(k, n) per group: successes and trials."""
    agg = tr.groupby(keys, sort=False)["ok"].agg(["sum", "size"])
    return {(idx if isinstance(idx, tuple) else (idx,)): (int(s), int(n))
            for idx, s, n in zip(agg.index, agg["sum"], agg["size"], strict=True)}


def _hands(tr: pd.DataFrame, ablated: bool) -> list[str]:
    return sorted((h for h in tr["hand"].unique() if is_ablated(h) == ablated), key=hand_sort_key)


def label_sort_key(label: str) -> list[tuple[int, object]]:
    """Numbers inside a label compare as numbers: ``steps=2`` before ``steps=10``."""
    return [(1, int(part)) if part.isdigit() else (0, part) for part in re.split(r"(\d+)", label)]


def _labels(tr: pd.DataFrame) -> list[str]:
    """Row order of every table: by label, numbers in it compared as numbers."""
    return sorted(tr["label"].unique(), key=label_sort_key)


# --------------------------------------------------------------------------------------------
# cells


def format_rate(k: int, n: int) -> str:
    """The paper's cell: ``86.05 (3442/4000)``."""
    return f"{100.0 * k / n:.2f} ({k}/{n})" if n else MISSING


def _pct(x: float, digits: int = 1) -> str:
    return f"{100.0 * x:.{digits}f}"


def _num(x: float, digits: int = 2) -> str:
    return MISSING if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


# --------------------------------------------------------------------------------------------
# success tables


def success_table(tr: pd.DataFrame, hands: list[str], title: str, *, timing: bool) -> Table:
    """Rows = methods, columns = hands + Avg (mean of per-hand rates) [+ ms/grasp]."""
    counts = _counts(tr, ["label", "hand"])
    columns = ["Method", *hands, "Avg"] + (["ms/grasp"] if timing else [])
    rows, partial = [], False
    for label in _labels(tr[tr["hand"].isin(hands)]):
        cells, rates = [], []
        for hand in hands:
            k, n = counts.get((label, hand), (0, 0))
            cells.append(format_rate(k, n))
            if n:
                rates.append(k / n)
        partial |= len(rates) < len(hands)
        avg = f"{100.0 * float(np.mean(rates)):.2f}" if rates else MISSING
        row = [label, *cells, avg]
        if timing:
            row.append(_num(_ms_per_grasp(tr[(tr["label"] == label) & tr["hand"].isin(hands)]), 1))
        rows.append(row)
    notes = ["Cells: success rate in % (successes/trials). Avg: mean of the per-hand rates."]
    if partial:
        notes.append("Avg is over the hands a method was run on; '-' marks hands it was not run on.")
    notes += coverage_notes(tr, hands)
    if timing:
        notes.append("ms/grasp: generation time per grasp, mean over (hand, object) pairs.")
    return Table(title, columns, rows, notes)


def coverage_notes(tr: pd.DataFrame, hands: list[str], most: int = 4) -> list[str]:
    """A warning when rows of one column cover different objects (a run still going, or one
    made with ``--objects`` of its own): their rates are then not like for like."""
    objects = tr.groupby(["hand", "label"])["object"].nunique()
    short = []
    for hand in hands:
        if hand not in objects.index.get_level_values("hand"):
            continue
        per_label = objects.loc[hand]
        short += [f"{label} has {n} of {per_label.max()} objects on {hand}"
                  for label, n in per_label.items() if n < per_label.max()]
    if not short:
        return []
    listed = "; ".join(short[:most]) + (f"; and {len(short) - most} more" if len(short) > most else "")
    return [f"Not like for like: {listed}. The ablation tables compare on shared pairs only."]


def _ms_per_grasp(tr: pd.DataFrame) -> float:
    per_chunk = tr.groupby(["hand", "object"])["seconds_per_grasp"].mean().dropna()
    return float(per_chunk.mean() * 1000.0) if len(per_chunk) else math.nan


def interval_table(tr: pd.DataFrame, hands: list[str], title: str, *, n_boot: int, seed: int) -> Table:
    """Per cell: 95% Wilson interval over trials and cluster-bootstrap interval over objects."""
    counts = _counts(tr, ["label", "hand"])
    per_obj = tr.groupby(["label", "hand", "object"])["ok"].agg(["sum", "size"])
    rows = []
    for label in _labels(tr[tr["hand"].isin(hands)]):
        row = [label]
        for hand in hands:
            k, n = counts.get((label, hand), (0, 0))
            if not n:
                row.append(MISSING)
                continue
            obj = per_obj.loc[(label, hand)]
            w = wilson_interval(k, n)
            b = bootstrap_rate_interval(obj["sum"].to_numpy(), obj["size"].to_numpy(), n_boot=n_boot, seed=seed)
            row.append(f"[{_pct(w[0])}, {_pct(w[1])}] / boot [{_pct(b[0])}, {_pct(b[1])}]")
        rows.append(row)
    notes = [
        "First: 95% Wilson score interval (trials independent). "
        f"boot: 95% percentile interval of a bootstrap over objects (B={n_boot}, seed {seed}); "
        "it is wider when success depends on the object.",
    ]
    return Table(title, ["Method", *hands], rows, notes)


@dataclass(frozen=True)
class Difference:
    """Variant minus reference success rate (fractions), with its 95% paired interval."""

    estimate: float
    low: float
    high: float

    @property
    def verdict(self) -> str:
        return "higher" if self.low > 0 else "lower" if self.high < 0 else "no clear difference"


@dataclass(frozen=True)
class Comparison:
    """One report row (``variant``) against another (``reference``), on the pairs both ran."""

    reference: str
    variant: str
    hands: list[str]
    per_hand: list[Difference | None]  # None: the hand has no shared pairs
    average: Difference  # of the mean per-hand rates
    trials: int  # the variant's trials in the shared pairs


@dataclass(frozen=True, kw_only=True)
class AblationComparison(Comparison):
    """One variant of a method against the method's default-options run."""

    method: str


def compare_rows(tr: pd.DataFrame, reference: str, variant: str, hands: list[str], *,
                 n_boot: int, seed: int) -> Comparison | None:
    """``variant`` minus ``reference`` (two labels of ``tr``), per hand and on average.

    Both sides are restricted to the (hand, object) pairs both ran, so a run that is still
    going (or ran on fewer objects) is compared like for like. The interval is a paired
    bootstrap over objects (:func:`~ggn_bench.stats.bootstrap_difference_interval`): the
    objects are shared, and most of the spread of a success rate is between objects.
    ``None`` when the two rows share no pair.
    """
    sub = tr[tr["hand"].isin(hands) & tr["label"].isin([reference, variant])]
    per_pair = sub.groupby(["label", "hand", "object"])["ok"].agg(["sum", "size"])
    if reference not in per_pair.index or variant not in per_pair.index:
        return None
    pairs = set(per_pair.loc[reference].index) & set(per_pair.loc[variant].index)
    if not pairs:
        return None
    objects = sorted({o for _, o in pairs})
    ka, na, kb, nb = (np.zeros((len(objects), len(hands)), dtype=np.int64) for _ in range(4))
    for j, h in enumerate(hands):
        for i, o in enumerate(objects):
            if (h, o) in pairs:
                ka[i, j], na[i, j] = per_pair.loc[(reference, h, o)]
                kb[i, j], nb[i, j] = per_pair.loc[(variant, h, o)]
    counts = (ka, na, kb, nb)
    average = _difference(counts, list(range(len(hands))), n_boot=n_boot, seed=seed)
    assert average is not None  # there are shared pairs
    per_hand = [_difference(counts, [j], n_boot=n_boot, seed=seed) for j in range(len(hands))]
    return Comparison(reference, variant, list(hands), per_hand, average, int(nb.sum()))


def ablation_comparisons(tr: pd.DataFrame, hands: list[str], *, n_boot: int, seed: int) -> list[AblationComparison]:
    """Per method run with several option sets: each variant minus the default-options run
    (:func:`compare_rows`)."""
    out = []
    tr = tr[tr["hand"].isin(hands)]
    for method in sorted(tr["method"].unique()):
        sub = tr[tr["method"] == method]
        references = sorted(sub.loc[sub["default_options"], "label"].unique())
        if len(references) != 1:
            continue  # no single run of the method as published to compare against
        for label in (lab for lab in _labels(sub) if lab != references[0]):
            c = compare_rows(sub, references[0], label, hands, n_boot=n_boot, seed=seed)
            if c is not None:
                fields = {f.name: getattr(c, f.name) for f in dataclasses.fields(c)}  # asdict would copy
                out.append(AblationComparison(**fields, method=method))
    return out


def method_comparisons(tr: pd.DataFrame, hands: list[str], *, n_boot: int, seed: int) -> list[Comparison]:
    """Every pair of methods, each by its one default-options run (:func:`compare_rows`), the
    one ahead on average minus the other, so a row reads "A beats B by d". A method with no
    default-options run, or several, is left out."""
    tr = tr[tr["hand"].isin(hands) & tr["default_options"]]
    runs = {m: labels[0] for m, labels in ((m, sorted(tr.loc[tr["method"] == m, "label"].unique()))
                                           for m in sorted(tr["method"].unique())) if len(labels) == 1}
    methods = sorted(runs)
    out = []
    for i, a in enumerate(methods):
        for b in methods[i + 1:]:
            c = compare_rows(tr, runs[a], runs[b], hands, n_boot=n_boot, seed=seed)
            if c is not None and c.average.estimate < 0:
                c = compare_rows(tr, runs[b], runs[a], hands, n_boot=n_boot, seed=seed)
            if c is not None:
                out.append(c)
    return out


def _difference(counts: tuple[np.ndarray, ...], cols: list[int], *, n_boot: int, seed: int) -> Difference | None:
    ka, na, kb, nb = (c[:, cols] for c in counts)
    if not nb.any():
        return None
    est, (lo, hi) = bootstrap_difference_interval((ka, na), (kb, nb), n_boot=n_boot, seed=seed)
    return Difference(est, lo, hi)


def _difference_cell(d: Difference | None) -> str:
    return MISSING if d is None else f"{100 * d.estimate:+.2f} [{100 * d.low:+.1f}, {100 * d.high:+.1f}]"


def ablation_tables(comparisons: Sequence[AblationComparison], *, n_boot: int, seed: int,
                    scope: str = "") -> list[Table]:
    """One table per method of :func:`ablation_comparisons`: rows = variants; ``scope`` names
    the hands in the title when it is not the base hands."""
    tables = []
    for method in sorted({c.method for c in comparisons}):
        group = [c for c in comparisons if c.method == method]
        ref, hands = group[0].reference, group[0].hands
        rows = [[c.variant, *map(_difference_cell, c.per_hand), _difference_cell(c.average), c.average.verdict,
                 str(c.trials)] for c in group]
        notes = [
            f"Cells: success rate of the variant minus that of {ref}, in percentage points, "
            f"with a 95% paired bootstrap interval over objects (B={n_boot}, seed {seed}). "
            "Avg: difference of the mean per-hand rates.",
            "Only the (hand, object) pairs both runs have are compared; Trials counts the variant's. "
            "Verdict: higher / lower where the Avg interval excludes 0.",
        ]
        where = f" ({scope})" if scope else ""
        tables.append(Table(f"Ablations of {method}{where}: difference to {ref}",
                            ["Variant", *hands, "Avg", "Verdict", "Trials"], rows, notes))
    return tables


def method_tables(comparisons: Sequence[Comparison], *, n_boot: int, seed: int, scope: str = "") -> list[Table]:
    """The :func:`method_comparisons` as one table (none with fewer than two methods)."""
    if not comparisons:
        return []
    hands = comparisons[0].hands
    rows = [[f"{c.variant} - {c.reference}", *map(_difference_cell, c.per_hand), _difference_cell(c.average),
             c.average.verdict, str(c.trials)] for c in comparisons]
    notes = [
        "Each method by its default-options run. Cells: success rate of the first minus the second, "
        f"in percentage points, with a 95% paired bootstrap interval over objects (B={n_boot}, seed {seed}); "
        "the first is the one ahead on Avg (mean of the per-hand rates).",
        "Only the (hand, object) pairs both runs have are compared; Trials counts the first's. "
        "Verdict: higher where the Avg interval excludes 0.",
    ]
    where = f" ({scope})" if scope else ""
    return [Table(f"Differences between methods{where}", ["Comparison", *hands, "Avg", "Verdict", "Trials"],
                  rows, notes)]


# --------------------------------------------------------------------------------------------
# option sweeps

OptionDefault = Callable[[str, str], object]


def registered_option_default(method: str, option: str) -> object:
    """The default of a registered method's option (imports the generator, so only on demand)."""
    from ggn_bench.generators.registry import option_default

    return option_default(method, option)


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep, counted on the (hand, object) pairs every run of the sweep has."""

    value: float
    label: str  # the run's row label in the other tables
    is_default: bool  # the default-options run, placed at the option's default value
    counts: list[tuple[int, int]]  # (successes, trials) per hand of the sweep
    average: float  # mean of the per-hand rates (fraction) ...
    low: float  # ... and its 95% bootstrap interval over objects
    high: float
    ms_per_grasp: float


@dataclass(frozen=True)
class OptionSweep:
    """Runs of one method that differ in one numeric option only (the paper's K sweep)."""

    method: str
    option: str
    hands: list[str]
    objects: list[int]  # per hand: objects every run of the sweep has
    points: list[SweepPoint]  # by value


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _sweep_members(metas: Mapping[str, RunMeta], labels: Mapping[str, str],
                   option_default: OptionDefault) -> dict[tuple[str, str], dict[float, tuple[str, bool]]]:
    """(method, option) -> {value: (label, is_default)} for runs that set nothing but ``option``.

    Runs are only swept together when method version, seed, grasps and protocol agree.
    """
    groups: dict[tuple[object, ...], list[str]] = defaultdict(list)
    for rid in sorted(metas):
        m = metas[rid]
        groups[(m.method, m.method_version, m.seed, m.grasps, m.protocol_hash)].append(rid)
    found: dict[tuple[str, str], dict[float, tuple[str, bool]]] = {}
    for (method, *_), rids in sorted(groups.items(), key=lambda kv: str(kv[0])):
        singles = {rid: next(iter(metas[rid].options.items())) for rid in rids if len(metas[rid].options) == 1}
        for option in sorted({k for k, v in singles.values() if _is_number(v)}):
            members = {float(v): (labels[rid], False) for rid, (k, v) in singles.items() if k == option}
            default = option_default(str(method), option)
            for rid in (r for r in rids if not metas[r].options):
                if _is_number(default):
                    members[float(default)] = (labels[rid], True)  # preferred over a run setting it
            if len(members) >= 3:  # two points are an ablation, which has its own table
                found[(str(method), option)] = dict(sorted(members.items()))
    return found


def option_sweeps(tr: pd.DataFrame, metas: Mapping[str, RunMeta], hands: list[str], *, n_boot: int, seed: int,
                  option_default: OptionDefault = registered_option_default) -> list[OptionSweep]:
    """Every sweep in the runs: success (per hand, and Avg with its interval) and time per value.

    All points are counted on the pairs every point has, so a run still going shrinks the
    sweep instead of mixing objects; a hand some point lacks entirely is left out.
    """
    out = []
    tr = tr[tr["hand"].isin(hands)]
    for (method, option), members in _sweep_members(metas, run_labels(metas), option_default).items():
        sub = tr[tr["label"].isin([label for label, _ in members.values()])]
        pair_sets = [set(zip(*(sub.loc[sub["label"] == label, c] for c in ("hand", "object")), strict=True))
                     for label, _ in members.values()]
        shared = set.intersection(*pair_sets)
        swept_hands = [h for h in hands if any(ph == h for ph, _ in shared)]
        objects = sorted({o for _, o in shared})
        if not swept_hands:
            continue
        on_shared = sub[[p in shared for p in zip(sub["hand"], sub["object"], strict=True)]]
        per_pair = on_shared.groupby(["label", "hand", "object"])["ok"].agg(["sum", "size"])
        points = []
        for value, (label, is_default) in members.items():
            grid = per_pair.loc[label].reindex(pd.MultiIndex.from_product([swept_hands, objects]), fill_value=0)
            k, n = (grid[c].to_numpy(dtype=np.int64).reshape(len(swept_hands), len(objects)).T for c in ("sum", "size"))
            est, (lo, hi) = bootstrap_mean_rate_interval(k, n, n_boot=n_boot, seed=seed)
            points.append(SweepPoint(value, label, is_default, list(zip(k.sum(axis=0).tolist(), n.sum(axis=0).tolist(),
                                                                        strict=True)),
                                     est, lo, hi, _ms_per_grasp(on_shared[on_shared["label"] == label])))
        per_hand = [len({o for h, o in shared if h == hand}) for hand in swept_hands]
        out.append(OptionSweep(method, option, swept_hands, per_hand, points))
    return out


def format_value(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


def sweep_tables(sweeps: Sequence[OptionSweep], *, n_boot: int, seed: int, scope: str = "") -> list[Table]:
    """One table per sweep: rows = option values, success per hand, Avg [interval], ms/grasp."""
    tables = []
    for sw in sweeps:
        rows = [[format_value(p.value) + (" (default)" if p.is_default else ""),
                 *(format_rate(k, n) for k, n in p.counts),
                 f"{100 * p.average:.2f} [{_pct(p.low)}, {_pct(p.high)}]",
                 _num(p.ms_per_grasp, 1)] for p in sw.points]
        coverage = (f"the {sw.objects[0]} objects" if len(set(sw.objects)) == 1 else
                    "the objects (" + ", ".join(f"{h} {n}" for h, n in zip(sw.hands, sw.objects, strict=True)) + ")")
        notes = [
            f"Runs of {sw.method} that differ only in {sw.option}, each counted on {coverage} every run has. "
            "Avg: mean of the per-hand rates, with a 95% bootstrap interval over "
            f"objects (B={n_boot}, seed {seed}); ms/grasp: generation time per grasp.",
            "Paired differences to the default run, with their intervals, are in the ablation table.",
        ]
        where = f" ({scope})" if scope else ""
        tables.append(Table(f"Sweep of {sw.method} over {sw.option}{where}",
                            [sw.option, *sw.hands, "Avg", "ms/grasp"], rows, notes))
    return tables


def per_object_tables(tr: pd.DataFrame) -> list[Table]:
    """One table per method: rows = objects, columns = hands, cells = success % (k/n)."""
    tables = []
    for label in _labels(tr):
        sub = tr[tr["label"] == label]
        hands = sorted(sub["hand"].unique(), key=hand_sort_key)
        counts = _counts(sub, ["object", "hand"])
        rows = [[obj, *(format_rate(*counts.get((obj, h), (0, 0))) for h in hands)]
                for obj in sorted(sub["object"].unique())]
        tables.append(Table(f"Per-object success: {label}", ["Object", *hands], rows))
    return tables


# --------------------------------------------------------------------------------------------
# penetration, failures, diversity


def penetration_table(tr: pd.DataFrame) -> Table:
    """Penetration depth statistics per method x hand, over the trials that ran."""
    rows = []
    for (label, hand), sub in _by_method_hand(tr):
        pen = sub.loc[sub["ran"], "penetration_mm"].dropna().to_numpy()
        stats = ([np.mean(pen), np.median(pen), np.percentile(pen, 95)] if len(pen) else [math.nan] * 3)
        over = 100.0 * float(np.mean(pen > PENETRATION_LIMIT_MM)) if len(pen) else math.nan
        rows.append([label, hand, str(len(pen)), *(_num(float(s)) for s in stats), _num(over),
                     str(int((~sub["ran"]).sum()))])
    columns = ["Method", "Hand", "Trials", "Mean (mm)", "Median (mm)", "P95 (mm)",
               f"> {PENETRATION_LIMIT_MM:g} mm (%)", "Not run"]
    notes = ["Over trials that ran and have a penetration value; 'Not run': trials with a failure reason."]
    return Table("Penetration per method and hand", columns, rows, notes, key_columns=2)


def _by_method_hand(tr: pd.DataFrame) -> list[tuple[tuple[str, str], pd.DataFrame]]:
    groups = dict(list(tr.groupby(["label", "hand"], sort=False)))
    return sorted(groups.items(), key=lambda kv: (kv[0][0], hand_sort_key(kv[0][1])))


def failure_table(tr: pd.DataFrame) -> Table:
    """The most frequent reasons why trials could not be run, per method."""
    failed = tr[~tr["ran"]].copy()
    failed["reason"] = failed["failure"].astype(str).map(_short_reason)
    rows = []
    for label in _labels(failed):
        sub = failed[failed["label"] == label]
        top = sub.groupby("reason")["hand"].agg(["size", lambda h: ", ".join(sorted(set(h), key=hand_sort_key))])
        top.columns = ["count", "hands"]
        top = top.sort_values("count", ascending=False, kind="stable").head(TOP_FAILURE_REASONS)
        rows += [[label, reason, r["hands"], str(int(r["count"]))] for reason, r in top.iterrows()]
    notes = [f"{len(failed)} of {len(tr)} trials could not be run; they count as failures in every rate.",
             f"Top {TOP_FAILURE_REASONS} reasons per method (first line, at most 80 characters)."]
    return Table("Trials that could not be run", ["Method", "Reason", "Hands", "Count"], rows, notes, key_columns=3)


def _short_reason(text: str) -> str:
    line = text.strip().splitlines()[0] if text.strip() else "(empty)"
    return line if len(line) <= 80 else line[:77] + "..."


def diversity_table(tr: pd.DataFrame) -> Table:
    """DRO-Grasp-style diversity: standard deviations over a method x hand's successful grasps."""
    rows = []
    for (label, hand), sub in _by_method_hand(tr):
        ok = sub[sub["ok"]]
        d = grasp_diversity(ok["palm_pose"].tolist(), ok["q"].tolist())
        rows.append([label, hand, str(len(ok)), _num(d.translation_cm), _num(d.rotation_rad, 3),
                     _num(d.joints_rad, 3)])
    notes = [
        "Successful grasps pooled over objects (as DRO-Grasp's validate.py pools q); std with ddof=1.",
        "Translation: mean over x, y, z of the std of the palm position, cm. "
        "Rotation: mean over 3 axes of the std of intrinsic XYZ Euler angles (rad) of each palm "
        "rotation relative to the mean rotation (relative, so angles never wrap at +-pi). "
        "Joints: mean over joints of the std of q, rad. '-': fewer than 2 successful grasps.",
    ]
    columns = ["Method", "Hand", "Successes", "Translation (cm)", "Rotation (rad)", "Joints (rad)"]
    return Table("Grasp diversity (successful grasps)", columns, rows, notes, key_columns=2)


# --------------------------------------------------------------------------------------------
# all tables


def build_tables(df: pd.DataFrame, metas: Mapping[str, RunMeta], *, n_boot: int = 2000, seed: int = 0,
                 option_default: OptionDefault = registered_option_default) -> list[Table]:
    """Every table of the report, in the paper's order; tables with nothing to show are left out.

    ``option_default`` gives the value a default-options run used, to place it on a sweep.
    """
    tr = trials_frame(df, metas)
    if tr.empty:
        return [Table("Success rate per hand", ["Method"], [], ["No trials in the given runs."])]
    base, ablated = _hands(tr, ablated=False), _hands(tr, ablated=True)
    not_run = int((~tr["ran"]).sum())
    run_note = (f"{not_run} of {len(tr)} trials could not be run (generator error, NaN grasp, timeout); "
                "they count as failures.")
    tables: list[Table] = []
    if base:
        t1 = success_table(tr, base, "Success rate per hand", timing=True)
        tables.append(dataclasses.replace(t1, notes=[*t1.notes, run_note]))
        tables.append(interval_table(tr, base, "95% intervals: success rate per hand", n_boot=n_boot, seed=seed))
        tables.append(success_table(_with_penetration_limit(tr), base,
                                    f"Success rate per hand (success, penetration <= {PENETRATION_LIMIT_MM:g} mm)",
                                    timing=False))
        tables += method_tables(method_comparisons(tr, base, n_boot=n_boot, seed=seed), n_boot=n_boot, seed=seed)
        tables += ablation_tables(ablation_comparisons(tr, base, n_boot=n_boot, seed=seed), n_boot=n_boot, seed=seed)
        tables += sweep_tables(option_sweeps(tr, metas, base, n_boot=n_boot, seed=seed, option_default=option_default),
                               n_boot=n_boot, seed=seed)
    if ablated:
        tables.append(success_table(tr, ablated, "Finger removal", timing=False))
        tables.append(interval_table(tr, ablated, "95% intervals: finger removal", n_boot=n_boot, seed=seed))
        tables += method_tables(method_comparisons(tr, ablated, n_boot=n_boot, seed=seed),
                                n_boot=n_boot, seed=seed, scope="finger removal")
        tables += ablation_tables(ablation_comparisons(tr, ablated, n_boot=n_boot, seed=seed),
                                  n_boot=n_boot, seed=seed, scope="finger removal")
        tables += sweep_tables(option_sweeps(tr, metas, ablated, n_boot=n_boot, seed=seed,
                                             option_default=option_default),
                               n_boot=n_boot, seed=seed, scope="finger removal")
    tables += per_object_tables(tr)
    tables.append(penetration_table(tr))
    if not_run:
        tables.append(failure_table(tr))
    tables.append(diversity_table(tr))
    return tables


# --------------------------------------------------------------------------------------------
# renderers


def render_markdown(tables: Sequence[Table]) -> str:
    """GitHub-flavoured pipe tables, one ``###`` heading each."""
    out = []
    for t in tables:
        align = [":---" if i < t.key_columns else "---:" for i in range(len(t.columns))]
        lines = [f"### {t.title}", "", _md_row(t.columns), _md_row(align)]
        lines += [_md_row(r) for r in t.rows]
        lines += [""] + [f"- {n}" for n in t.notes] if t.notes else []
        out.append("\n".join(lines))
    return "\n\n".join(out) + "\n"


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "<": r"\textless{}", ">": r"\textgreater{}",
}


def latex_escape(text: str) -> str:
    return "".join(_LATEX_SPECIAL.get(c, c) for c in text)


def render_latex(tables: Sequence[Table]) -> str:
    """booktabs tables (``\\usepackage{booktabs}``), one ``table`` float each."""
    out = []
    for t in tables:
        spec = "l" * t.key_columns + "r" * (len(t.columns) - t.key_columns)
        lines = [r"\begin{table}[t]", r"\centering", rf"\caption{{{latex_escape(t.title)}}}",
                 rf"\begin{{tabular}}{{{spec}}}", r"\toprule",
                 " & ".join(latex_escape(c) for c in t.columns) + r" \\", r"\midrule"]
        lines += [" & ".join(latex_escape(c) for c in r) + r" \\" for r in t.rows]
        lines += [r"\bottomrule", r"\end{tabular}"]
        lines += [rf"\par\smallskip{{\footnotesize {latex_escape(n)}}}" for n in t.notes]
        lines.append(r"\end{table}")
        out.append("\n".join(lines))
    return "\n\n".join(out) + "\n"


def render_csv(tables: Sequence[Table]) -> str:
    """One section per table: ``# title`` and ``# note`` lines, then CSV; blank line between."""
    out = []
    for t in tables:
        buf = io.StringIO()
        buf.write(f"# {t.title}\n")
        buf.writelines(f"# {n}\n" for n in t.notes)
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(t.columns)
        writer.writerows(t.rows)
        out.append(buf.getvalue())
    return "\n".join(out)


def render_json(tables: Sequence[Table]) -> str:
    """A JSON list of ``{title, columns, rows, notes}``."""
    return json.dumps([t.as_dict() for t in tables], indent=2) + "\n"


def render_html(tables: Sequence[Table]) -> str:
    """A standalone HTML page with one ``<table>`` per table."""
    parts = ["<!DOCTYPE html>", '<html><head><meta charset="utf-8"><title>ggn-bench report</title>',
             "<style>table{border-collapse:collapse;margin-bottom:1em}td,th{padding:2px 8px;"
             "border-bottom:1px solid #ccc;text-align:right}.k{text-align:left}</style></head><body>"]
    for t in tables:
        cls = [' class="k"' if i < t.key_columns else "" for i in range(len(t.columns))]
        parts.append(f"<h3>{html.escape(t.title)}</h3><table>")
        parts.append("<tr>" + "".join(f"<th{c}>{html.escape(h)}</th>" for c, h in zip(cls, t.columns, strict=True)) + "</tr>")
        parts += ["<tr>" + "".join(f"<td{c}>{html.escape(v)}</td>" for c, v in zip(cls, r, strict=True)) + "</tr>"
                  for r in t.rows]
        parts.append("</table>")
        parts += [f"<p><small>{html.escape(n)}</small></p>" for n in t.notes]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


Renderer = Callable[[Sequence[Table]], str]
RENDERERS: dict[str, Renderer] = {
    "md": render_markdown,
    "latex": render_latex,
    "csv": render_csv,
    "json": render_json,
    "html": render_html,
}


def render(tables: Sequence[Table], fmt: str) -> str:
    """Render with the registered renderer for ``fmt`` (a key of :data:`RENDERERS`)."""
    try:
        renderer = RENDERERS[fmt]
    except KeyError:
        raise GGNError(f"{fmt}: unknown report format (choose from {', '.join(RENDERERS)})") from None
    return renderer(tables)
