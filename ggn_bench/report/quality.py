"""The report's grasp-quality tables: analytic metrics beside simulated success (docs/metrics.md).

Per method and hand: mean and median of each per-grasp metric, the share of objects with at
least one success, DexGraspBench-style diversity (cumulative PCA variance of the joints), and
how well each metric predicts success (ROC AUC with a bootstrap interval over objects). Built
from the trials frame only, like every table.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ggn_bench.hands.names import hand_sort_key
from ggn_bench.metrics.columns import REPORTED, MetricInfo
from ggn_bench.metrics.roc import auc_interval
from ggn_bench.metrics.spread import COMPONENTS, cumulative_explained_variance
from ggn_bench.report.frame import row_labels
from ggn_bench.report.labels import label_sort_key
from ggn_bench.report.table import MISSING, Table, format_rate, num

FORCE_CLOSURE = ("q1", "dfc", "qp_residual")
CONTACT = ("contact_count", "contact_distance_mm", "penetration_mm", "self_penetration_mm")
_INFO = {m.column: m for m in REPORTED}


def has_metrics(tr: pd.DataFrame) -> pd.Series:
    """Trials whose grasp metrics were computed (``metrics_version`` set)."""
    return tr["metrics_version"].notna() if "metrics_version" in tr else pd.Series(False, index=tr.index)


def _groups(tr: pd.DataFrame) -> list[tuple[tuple[str, str], pd.DataFrame]]:
    """(method, hand) groups in the report's row order."""
    groups = dict(list(tr.groupby(["label", "hand"], sort=False)))
    return sorted(groups.items(), key=lambda kv: (label_sort_key(kv[0][0]), hand_sort_key(kv[0][1])))


def _heading(info: MetricInfo) -> str:
    return f"{info.label} ({info.unit})" if info.unit else info.label


def metric_summary_tables(tr: pd.DataFrame) -> list[Table]:
    """Mean and median of each metric per method x hand, over the trials with metrics."""
    sub = tr[has_metrics(tr)]
    if sub.empty:
        return []
    fc_cols = ["Method", "Hand", "Grasps", "Force-closure (%)"]
    for c in FORCE_CLOSURE:
        fc_cols += [f"{_heading(_INFO[c])} mean", f"{_heading(_INFO[c])} median"]
    ct_cols = ["Method", "Hand", "Grasps"]
    for c in CONTACT:
        ct_cols += [f"{_heading(_INFO[c])} mean", f"{_heading(_INFO[c])} median"]
    fc_rows, ct_rows = [], []
    for (label, hand), g in _groups(sub):
        fc = [label, hand, str(len(g)), num(100.0 * float((g["q1"] > 0).mean()), 1)]
        fc += [cell for c in FORCE_CLOSURE for cell in _mean_median(g[c], 3)]
        ct = [label, hand, str(len(g))] + [cell for c in CONTACT for cell in _mean_median(g[c], 2)]
        fc_rows.append(fc)
        ct_rows.append(ct)
    fc_notes = [
        "Of the grasp as generated, on the object's collision geometry, with the protocol's friction; "
        "contacts: hand links within 5 mm of the surface, one per link (docs/metrics.md).",
        "Q1: Ferrari-Canny epsilon (8-edge friction cones, torque over the object's radius about its centre "
        "of mass), 0 when not force-closure; Force-closure: share of grasps with Q1 > 0. DFC: norm of the "
        "summed unit normal wrenches. QP residual: least net wrench of cone forces with total normal force 1. "
        "Lower is better for DFC and QP residual; both are left out of the mean for a grasp without contacts.",
    ]
    ct_notes = [
        "Contacts: hand links within 2 mm of the object's surface. Contact distance: mean over fingers of "
        "each finger's closest distance, clipped to [0, 10] mm. Penetration: the stored hand-object "
        "penetration. Self-penetration: deepest surface sample of one link inside another (a link and its "
        "parent left out).",
    ]
    missing = int((~has_metrics(tr) & tr["ran"]).sum())
    if missing:
        ct_notes.append(f"{missing} trials that ran have no metrics (run `ggn-bench metrics` on their runs).")
    return [Table("Grasp metrics: force closure", fc_cols, fc_rows, fc_notes, key_columns=2),
            Table("Grasp metrics: contacts and penetration", ct_cols, ct_rows, ct_notes, key_columns=2)]


def _mean_median(values: pd.Series, digits: int) -> list[str]:
    v = values.dropna().to_numpy(dtype=float)
    return [num(float(np.mean(v)), digits), num(float(np.median(v)), digits)] if len(v) else [MISSING, MISSING]


def object_success_table(tr: pd.DataFrame, hands: list[str], title: str) -> Table:
    """Per method x hand: objects with at least one successful grasp, of the objects tried."""
    any_ok = tr.groupby(["label", "hand", "object"])["ok"].any()
    rows = []
    for label in row_labels(tr[tr["hand"].isin(hands)]):
        cells, rates = [], []
        for hand in hands:
            if (label, hand) not in any_ok.index.droplevel("object"):
                cells.append(MISSING)
                continue
            objs = any_ok.loc[(label, hand)]
            cells.append(format_rate(int(objs.sum()), len(objs)))
            rates.append(float(objs.mean()))
        rows.append([label, *cells, num(100.0 * float(np.mean(rates)), 2) if rates else MISSING])
    notes = ["Cells: % of objects with at least one successful grasp (objects/objects tried), as DexGraspBench's "
             "object success rate. Avg: mean of the per-hand rates."]
    return Table(title, ["Method", *hands, "Avg"], rows, notes)


def pca_diversity_table(tr: pd.DataFrame) -> Table:
    """DexGraspBench-style diversity: cumulative PCA variance of the joint vectors of a method x hand."""
    rows = []
    for (label, hand), g in _groups(tr[tr["ran"]]):
        q = [np.asarray(v, dtype=float) for v in g["q"]]
        q = np.array([v for v in q if v.shape == q[0].shape and np.isfinite(v).all()]) if q else np.empty((0, 0))
        share = cumulative_explained_variance(q) if q.ndim == 2 else np.full(COMPONENTS, np.nan)
        rows.append([label, hand, str(len(q)), *(num(100.0 * s, 1) for s in share)])
    columns = ["Method", "Hand", "Grasps", *(f"PC1-{k}" if k > 1 else "PC1" for k in range(1, COMPONENTS + 1))]
    notes = ["Cumulative % of the variance of the joint angles (all grasps that ran) in the first principal "
             "components, as DexGraspBench's diversity (src/task/statistic.py): lower is more diverse. "
             "Joints only: palm poses are in the DRO-style table; '-': fewer than 2 grasps."]
    return Table("Grasp diversity, DexGraspBench-style (PCA of the joints)", columns, rows, notes, key_columns=2)


def auc_table(tr: pd.DataFrame, *, n_boot: int, seed: int) -> Table | None:
    """Per method x hand (and per method over its hands): each metric's ROC AUC for success."""
    sub = tr[has_metrics(tr) & tr["ran"]]
    if sub.empty:
        return None
    rows = []
    for label in row_labels(sub):
        of_label = sub[sub["label"] == label]
        hand_groups = [(hand, g) for (lab, hand), g in _groups(of_label) if lab == label]
        if len(hand_groups) > 1:
            hand_groups.append(("all hands", of_label))
        for hand, g in hand_groups:
            cells = [_auc_cell(g, m, n_boot, seed) for m in REPORTED]
            rows.append([label, hand, str(len(g)), str(int(g["ok"].sum())), *cells])
    columns = ["Method", "Hand", "Trials", "Successes", *(m.label for m in REPORTED)]
    notes = [
        "ROC AUC of each metric as a predictor of simulated success: the probability that a random success "
        "scores better than a random failure (0.5: no information; below 0.5: the metric points the wrong "
        "way). Higher is better for Q1 and Contacts, lower for the others; a grasp without contacts ranks "
        "worst on DFC and QP residual.",
        f"[low, high]: 95% percentile interval of a bootstrap over objects (B={n_boot}, seed {seed}); "
        "'all hands' pools a method's hands, resampling objects with all their hands. '-': no success or no "
        "failure.",
    ]
    return Table("How well each grasp metric predicts success (ROC AUC)", columns, rows, notes, key_columns=2)


def _auc_cell(g: pd.DataFrame, info: MetricInfo, n_boot: int, seed: int) -> str:
    est = auc_interval(g[info.column].to_numpy(dtype=float), g["ok"].to_numpy(), g["object"].to_numpy(),
                       higher_is_better=info.higher_is_better, n_boot=n_boot, seed=seed)
    if not math.isfinite(est.auc):
        return MISSING
    return f"{est.auc:.3f} [{est.low:.2f}, {est.high:.2f}]"
