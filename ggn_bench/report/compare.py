"""Paired comparisons between report rows (methods, ablations) on the pairs both ran, with intervals."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ggn_bench.report.frame import row_labels
from ggn_bench.report.table import MISSING, Table
from ggn_bench.stats import (
    bootstrap_difference_interval,
)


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
        for label in (lab for lab in row_labels(sub) if lab != references[0]):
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
