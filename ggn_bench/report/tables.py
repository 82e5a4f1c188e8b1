"""The paper's tables, built from the results store.

Everything here reads the ``(DataFrame, {run_id: RunMeta})`` pair that
:func:`ggn_bench.store.load_results` returns and nothing else, so a table can always be
rebuilt from committed results without hands, objects, simulators or generators.
Tables are plain :class:`Table` values (title, columns, rows of strings, notes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from ggn_bench.diversity import grasp_diversity
from ggn_bench.hands.names import hand_sort_key
from ggn_bench.report.compare import (
    ablation_comparisons,
    ablation_tables,
    method_comparisons,
    method_tables,
)
from ggn_bench.report.frame import (
    hands_in,
    pair_counts,
    row_labels,
    trials_frame,
    with_penetration_limit,
)
from ggn_bench.report.labels import PENETRATION_LIMIT_MM, label_sort_key
from ggn_bench.report.quality import (
    auc_table,
    metric_summary_tables,
    object_success_table,
    pca_diversity_table,
)
from ggn_bench.report.sweeps import (
    OptionDefault,
    option_sweeps,
    recorded_option_value,
    sweep_tables,
)
from ggn_bench.report.table import MISSING, Table, format_rate, ms_per_grasp, num, pct
from ggn_bench.report.variation import variation_tables
from ggn_bench.stats import (
    bootstrap_rate_interval,
    wilson_interval,
)
from ggn_bench.store import RunMeta

TOP_FAILURE_REASONS = 5


def success_table(tr: pd.DataFrame, hands: list[str], title: str, *, timing: bool) -> Table:
    """Rows = methods, columns = hands + Avg (mean of per-hand rates) [+ ms/grasp]."""
    counts = pair_counts(tr, ["label", "hand"])
    columns = ["Method", *hands, "Avg"] + (["ms/grasp"] if timing else [])
    rows, partial = [], False
    for label in row_labels(tr[tr["hand"].isin(hands)]):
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
            row.append(num(ms_per_grasp(tr[(tr["label"] == label) & tr["hand"].isin(hands)]), 1))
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


def interval_table(tr: pd.DataFrame, hands: list[str], title: str, *, n_boot: int, seed: int) -> Table:
    """Per cell: 95% Wilson interval over trials and cluster-bootstrap interval over objects."""
    counts = pair_counts(tr, ["label", "hand"])
    per_obj = tr.groupby(["label", "hand", "object"])["ok"].agg(["sum", "size"])
    rows = []
    for label in row_labels(tr[tr["hand"].isin(hands)]):
        row = [label]
        for hand in hands:
            k, n = counts.get((label, hand), (0, 0))
            if not n:
                row.append(MISSING)
                continue
            obj = per_obj.loc[(label, hand)]
            w = wilson_interval(k, n)
            b = bootstrap_rate_interval(obj["sum"].to_numpy(), obj["size"].to_numpy(), n_boot=n_boot, seed=seed)
            row.append(f"[{pct(w[0])}, {pct(w[1])}] / boot [{pct(b[0])}, {pct(b[1])}]")
        rows.append(row)
    notes = [
        "First: 95% Wilson score interval (trials independent). "
        f"boot: 95% percentile interval of a bootstrap over objects (B={n_boot}, seed {seed}); "
        "it is wider when success depends on the object.",
    ]
    return Table(title, ["Method", *hands], rows, notes)


def per_object_tables(tr: pd.DataFrame) -> list[Table]:
    """One table per method: rows = objects, columns = hands, cells = success % (k/n)."""
    tables = []
    for label in row_labels(tr):
        sub = tr[tr["label"] == label]
        hands = sorted(sub["hand"].unique(), key=hand_sort_key)
        counts = pair_counts(sub, ["object", "hand"])
        rows = [[obj, *(format_rate(*counts.get((obj, h), (0, 0))) for h in hands)]
                for obj in sorted(sub["object"].unique())]
        tables.append(Table(f"Per-object success: {label}", ["Object", *hands], rows))
    return tables


def penetration_table(tr: pd.DataFrame) -> Table:
    """Penetration depth statistics per method x hand, over the trials that ran."""
    rows = []
    for (label, hand), sub in _by_method_hand(tr):
        pen = sub.loc[sub["ran"], "penetration_mm"].dropna().to_numpy()
        stats = ([np.mean(pen), np.median(pen), np.percentile(pen, 95)] if len(pen) else [math.nan] * 3)
        over = 100.0 * float(np.mean(pen > PENETRATION_LIMIT_MM)) if len(pen) else math.nan
        rows.append([label, hand, str(len(pen)), *(num(float(s)) for s in stats), num(over),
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
    for label in row_labels(failed):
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
        rows.append([label, hand, str(len(ok)), num(d.translation_cm), num(d.rotation_rad, 3),
                     num(d.joints_rad, 3)])
    notes = [
        "Successful grasps pooled over objects (as DRO-Grasp's validate.py pools q); std with ddof=1.",
        "Translation: mean over x, y, z of the std of the palm position, cm. "
        "Rotation: mean over 3 axes of the std of intrinsic XYZ Euler angles (rad) of each palm "
        "rotation relative to the mean rotation (relative, so angles never wrap at +-pi). "
        "Joints: mean over joints of the std of q, rad. '-': fewer than 2 successful grasps.",
    ]
    columns = ["Method", "Hand", "Successes", "Translation (cm)", "Rotation (rad)", "Joints (rad)"]
    return Table("Grasp diversity (successful grasps)", columns, rows, notes, key_columns=2)


def build_tables(df: pd.DataFrame, metas: Mapping[str, RunMeta], *, n_boot: int = 2000, seed: int = 0,
                 option_default: OptionDefault = recorded_option_value) -> list[Table]:
    """Every table of the report, in the paper's order; tables with nothing to show are left out.

    ``option_default`` gives the value a default-options run used, to place it on a sweep.
    """
    tr = trials_frame(df, metas)
    if tr.empty:
        return [Table("Success rate per hand", ["Method"], [], ["No trials in the given runs."])]
    base, ablated = hands_in(tr, ablated=False), hands_in(tr, ablated=True)
    not_run = int((~tr["ran"]).sum())
    run_note = (f"{not_run} of {len(tr)} trials could not be run (generator error, NaN grasp, timeout); "
                "they count as failures.")
    tables: list[Table] = []
    if base:
        t1 = success_table(tr, base, "Success rate per hand", timing=True)
        tables.append(dataclasses.replace(t1, notes=[*t1.notes, run_note]))
        tables.append(interval_table(tr, base, "95% intervals: success rate per hand", n_boot=n_boot, seed=seed))
        tables.append(object_success_table(tr, base, "Success per object: objects with a successful grasp"))
        tables.append(success_table(with_penetration_limit(tr), base,
                                    f"Success rate per hand (success, penetration <= {PENETRATION_LIMIT_MM:g} mm)",
                                    timing=False))
        tables += method_tables(method_comparisons(tr, base, n_boot=n_boot, seed=seed), n_boot=n_boot, seed=seed)
        tables += ablation_tables(ablation_comparisons(tr, base, n_boot=n_boot, seed=seed), n_boot=n_boot, seed=seed)
        tables += sweep_tables(option_sweeps(tr, metas, base, n_boot=n_boot, seed=seed, option_default=option_default),
                               n_boot=n_boot, seed=seed)
    if ablated:
        tables.append(success_table(tr, ablated, "Finger removal", timing=False))
        tables.append(interval_table(tr, ablated, "95% intervals: finger removal", n_boot=n_boot, seed=seed))
        tables.append(object_success_table(tr, ablated, "Finger removal: objects with a successful grasp"))
        tables += method_tables(method_comparisons(tr, ablated, n_boot=n_boot, seed=seed),
                                n_boot=n_boot, seed=seed, scope="finger removal")
        tables += ablation_tables(ablation_comparisons(tr, ablated, n_boot=n_boot, seed=seed),
                                  n_boot=n_boot, seed=seed, scope="finger removal")
        tables += sweep_tables(option_sweeps(tr, metas, ablated, n_boot=n_boot, seed=seed,
                                             option_default=option_default),
                               n_boot=n_boot, seed=seed, scope="finger removal")
    tables += variation_tables(tr, n_boot=n_boot, seed=seed)
    tables += per_object_tables(tr)
    tables.append(penetration_table(tr))
    tables += metric_summary_tables(tr)
    if not_run:
        tables.append(failure_table(tr))
    tables.append(diversity_table(tr))
    tables.append(pca_diversity_table(tr))
    auc = auc_table(tr, n_boot=n_boot, seed=seed)
    if auc is not None:
        tables.append(auc)
    return protocol_notes(tables, tr)


def protocol_notes(tables: list[Table], tr: pd.DataFrame) -> list[Table]:
    """When the runs of a report were judged by different protocols, say under each table which
    protocol hash its rows' runs used: their success rates are not measured the same way."""
    if tr["protocol_hash"].nunique() < 2:
        return tables
    protocols = tr.groupby("label")["protocol_hash"].agg(lambda s: ", ".join(sorted(s.dropna().unique())))
    out = []
    for t in tables:
        text = " | ".join([t.title, *(c for row in t.rows for c in row)])
        named = [lab for lab in protocols.index if lab in text] or list(protocols.index)  # the runs it shows
        used = "; ".join(f"{lab}: {protocols[lab]}" for lab in sorted(named, key=label_sort_key))
        note = f"Protocols differ between the runs; protocol hash per run: {used}."
        out.append(dataclasses.replace(t, notes=[*t.notes, note]))
    return out
