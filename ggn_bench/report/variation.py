"""Topology and shape variation (issue 39): every variant family against its base hands, paired.

A variant's success means little alone: a scaled Allegro is judged against the Allegro the same
method grasped on the same objects. Each difference is paired over objects (objects resampled
jointly for both sides, :func:`~ggn_bench.stats.bootstrap_difference_interval`), as the
method and ablation comparisons are.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ggn_bench.hands.names import base_hand, variant_family
from ggn_bench.report.frame import row_labels, shape_variants_in
from ggn_bench.report.table import MISSING, Table, format_rate
from ggn_bench.stats import bootstrap_difference_interval

FAMILY_LABELS = {"scaled": "scaled", "finger-scaled": "one finger scaled", "distal": "distal link removed",
                 "locked": "finger locked", "composed": "composed"}


def _paired_counts(per_pair: pd.DataFrame, label: str, variants: list[str]) -> tuple[np.ndarray, ...]:
    """(k_base, n_base, k_variant, n_variant), arrays (objects, variants): each variant beside its
    base hand on the objects where the method ran both (0 trials elsewhere)."""
    have = per_pair.loc[label] if label in per_pair.index.get_level_values(0) else per_pair.iloc[:0]
    objects = sorted(have.index.get_level_values("object").unique())
    counts = [np.zeros((len(objects), len(variants)), dtype=np.int64) for _ in range(4)]
    for j, v in enumerate(variants):
        for i, o in enumerate(objects):
            if (v, o) in have.index and (base_hand(v), o) in have.index:
                counts[0][i, j], counts[1][i, j] = have.loc[(base_hand(v), o)]
                counts[2][i, j], counts[3][i, j] = have.loc[(v, o)]
    return tuple(counts)


def _cell(counts: tuple[np.ndarray, ...], cols: list[int], n_boot: int, seed: int) -> tuple[str, str, str]:
    """(variant rate, base rate on the same objects, difference with its 95% interval)."""
    kb, nb, kv, nv = (c[:, cols] for c in counts)
    if not nv.any():
        return MISSING, MISSING, MISSING
    keep = (nv.sum(axis=1) > 0)
    est, (lo, hi) = bootstrap_difference_interval((kb[keep], nb[keep]), (kv[keep], nv[keep]), n_boot=n_boot, seed=seed)
    diff = f"{100 * est:+.2f} [{100 * lo:+.1f}, {100 * hi:+.1f}]"
    return format_rate(int(kv.sum()), int(nv.sum())), format_rate(int(kb.sum()), int(nb.sum())), diff


def variation_tables(tr: pd.DataFrame, *, n_boot: int, seed: int) -> list[Table]:
    """Per method: each family pooled (the mean of its members' differences), then each variant."""
    variants = shape_variants_in(tr)
    if not variants:
        return []
    families = list(dict.fromkeys(variant_family(v) for v in variants))
    members = {f: [v for v in variants if variant_family(v) == f] for f in families}
    per_pair = tr.groupby(["label", "hand", "object"])["ok"].agg(["sum", "size"])
    family_rows, variant_rows = [], []
    for label in row_labels(tr):
        counts = _paired_counts(per_pair, label, variants)
        if not counts[3].any():
            continue
        family_rows.append([label, *(_cell(counts, [variants.index(v) for v in members[f]], n_boot, seed)[2]
                                     for f in families)])
        for j, v in enumerate(variants):
            if counts[3][:, j].any():
                variant_rows.append([label, v, FAMILY_LABELS.get(variant_family(v), variant_family(v)), base_hand(v),
                                     *_cell(counts, [j], n_boot, seed)])
    note = ("Only objects where the method ran both the variant and its base hand count; intervals: 95% "
            f"percentile bootstrap over objects, paired (B={n_boot}, seed {seed}).")
    family_table = Table(
        "Topology and shape variation: success difference to the base hand, per family",
        ["Method", *(f"{FAMILY_LABELS.get(f, f)} ({len(members[f])})" for f in families)], family_rows,
        ["Cells: success rate of the family's variants minus that of their base hands, in percentage points, "
         "the mean over the family's members (their count in the heading), with its 95% interval.", note,
         "The families and how each is made: docs/hands.md, 'Variant families'."])
    variant_table = Table(
        "Topology and shape variation: every variant against its base hand",
        ["Method", "Hand", "Family", "Base", "Success", "Base, same objects", "Difference (points)"], variant_rows,
        ["Success: the variant's success rate in % (successes/trials); Base, same objects: the base hand's "
         "on the objects the variant ran.", note], key_columns=2)
    return [family_table, variant_table]
