"""Figures of the report: success per hand (Wilson error bars), a per-object heat map, ablations,
option sweeps (success and time against K), and the ROC curves of the grasp metrics.

Drawn on ``matplotlib.figure.Figure`` with the Agg canvas directly, never through pyplot, so
importing this module changes no global backend and the same data gives the same PNG.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ggn_bench.errors import GGNError
from ggn_bench.figures import save_png
from ggn_bench.hands.names import hand_sort_key, variant_family
from ggn_bench.metrics.columns import REPORTED
from ggn_bench.metrics.roc import roc_curve
from ggn_bench.report.compare import AblationComparison, ablation_comparisons
from ggn_bench.report.frame import trials_frame
from ggn_bench.report.labels import label_sort_key
from ggn_bench.report.sweeps import (
    OptionDefault,
    OptionSweep,
    format_value,
    option_sweeps,
    recorded_option_value,
)
from ggn_bench.stats import wilson_interval
from ggn_bench.store import RunMeta

DPI = 120
# rows (methods and variants) a success or per-object figure draws at most: beyond a few dozen
# bars or panels a figure is unreadable, and its drawing time grows faster than the panels (a
# figure of 1,000 heat maps did not finish in minutes); the tables hold every row
MOST_LABELS = 24
_HEAT = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")  # grey: pair not run


def _trials(df: pd.DataFrame, metas: Mapping[str, RunMeta], out_png: Path) -> pd.DataFrame:
    tr = trials_frame(df, metas)
    if tr.empty:
        raise GGNError(f"{out_png}: no trials to plot")
    return tr


def _save(fig: Figure, out_png: Path) -> Path:
    return save_png(fig, out_png, DPI)


def _shown_labels(tr: pd.DataFrame) -> tuple[list[str], str]:
    """The first :data:`MOST_LABELS` row labels in the tables' order, and a title suffix saying
    how many were left out (empty when none was)."""
    labels = sorted(tr["label"].unique(), key=label_sort_key)
    if len(labels) <= MOST_LABELS:
        return labels, ""
    return labels[:MOST_LABELS], f"\n(the first {MOST_LABELS} of {len(labels)} rows; the tables have all)"


def plot_success(df: pd.DataFrame, metas: Mapping[str, RunMeta], out_png: Path) -> Path:
    """Grouped bars: success rate per hand, one bar per method, 95% Wilson error bars."""
    tr = _trials(df, metas, out_png)
    hands = sorted(tr["hand"].unique(), key=hand_sort_key)
    labels, left_out = _shown_labels(tr)
    counts = tr.groupby(["label", "hand"])["ok"].agg(["sum", "size"])
    fig = Figure(figsize=(max(6.0, 0.9 * len(hands) * max(1, len(labels)) ** 0.5 + 3), 4.0), layout="constrained")
    ax = fig.add_subplot()
    width = 0.8 / len(labels)
    x = np.arange(len(hands))
    for i, label in enumerate(labels):
        rate, lo, hi = _rates_with_errors(counts, label, hands)
        ax.bar(x + (i - (len(labels) - 1) / 2) * width, rate, width, yerr=[lo, hi], capsize=2, label=label)
    ax.set_xticks(x, hands, rotation=30 if len(hands) > 4 else 0, ha="right" if len(hands) > 4 else "center")
    ax.set_ylim(0, 100)
    ax.set_ylabel("Success rate (%)")
    ax.set_title("Success per hand (95% Wilson intervals)" + left_out)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, out_png)


def _rates_with_errors(counts: pd.DataFrame, label: str, hands: list[str]) -> tuple[np.ndarray, ...]:
    rate, lo, hi = (np.full(len(hands), np.nan) for _ in range(3))
    for j, hand in enumerate(hands):
        if (label, hand) not in counts.index:
            continue
        k, n = (int(v) for v in counts.loc[(label, hand), ["sum", "size"]])
        w_lo, w_hi = wilson_interval(k, n)
        rate[j] = 100.0 * k / n
        lo[j], hi[j] = rate[j] - 100.0 * w_lo, 100.0 * w_hi - rate[j]
    return rate, np.nan_to_num(lo), np.nan_to_num(hi)


def plot_per_object(df: pd.DataFrame, metas: Mapping[str, RunMeta], out_png: Path) -> Path:
    """Heat map of success % (object x hand), one panel per method; grey = not run."""
    tr = _trials(df, metas, out_png)
    hands = sorted(tr["hand"].unique(), key=hand_sort_key)
    objects = sorted(tr["object"].unique())
    labels, left_out = _shown_labels(tr)
    rates = tr[tr["label"].isin(labels)].groupby(["label", "object", "hand"])["ok"].mean() * 100.0
    longest = max(len(o) for o in objects)  # the row labels take their width out of the figure's
    fig = Figure(figsize=(2.5 + 0.07 * longest + (0.5 * len(hands) + 0.5) * len(labels), 2.0 + 0.25 * len(objects)),
                 layout="constrained")
    axes = fig.subplots(1, len(labels), squeeze=False)[0]
    image = None
    for ax, label in zip(axes, labels, strict=True):
        grid = rates.loc[label].unstack("hand").reindex(index=objects, columns=hands).to_numpy(dtype=float)
        image = ax.imshow(np.ma.masked_invalid(grid), vmin=0, vmax=100, cmap=_HEAT, aspect="auto")
        ax.set_xticks(range(len(hands)), hands, rotation=45, ha="right", fontsize="small")
        ax.set_yticks(range(len(objects)), objects if ax is axes[0] else [], fontsize="small")
        ax.set_title(label, fontsize="medium")
    fig.colorbar(image, ax=list(axes), label="Success rate (%)")
    if left_out:
        fig.suptitle(left_out.strip(), fontsize="small")
    return _save(fig, out_png)


def plot_ablations(comparisons: list[AblationComparison], out_png: Path) -> Path:
    """Forest plot: each variant's difference to the default run (Avg with its 95% interval,
    per-hand estimates as markers), one panel per method."""
    if not comparisons:
        raise GGNError(f"{out_png}: no ablations to plot (a method needs a default-options run and a variant)")
    methods = sorted({c.method for c in comparisons})
    groups = [[c for c in comparisons if c.method == m] for m in methods]
    height = 1.2 + 0.35 * sum(len(g) for g in groups) + 0.6 * len(groups)
    longest = max(len(c.variant) for c in comparisons)
    fig = Figure(figsize=(6.5 + 0.065 * longest, height), layout="constrained")
    axes = fig.subplots(len(groups), 1, squeeze=False)[:, 0]
    markers = "os^Dv<>pP*"
    for ax, group in zip(axes, groups, strict=True):
        y = np.arange(len(group))[::-1]
        avg = np.array([[c.average.estimate, c.average.low, c.average.high] for c in group]) * 100.0
        ax.errorbar(avg[:, 0], y, xerr=[avg[:, 0] - avg[:, 1], avg[:, 2] - avg[:, 0]], fmt="o", color="k",
                    capsize=3, label="Avg (95% paired interval)", zorder=3)
        for j, hand in enumerate(group[0].hands):
            est = [100.0 * d.estimate if d is not None else np.nan for d in (c.per_hand[j] for c in group)]
            ax.scatter(est, y, marker=markers[j % len(markers)], s=18, alpha=0.7, label=hand, zorder=2)
        ax.axvline(0.0, color="0.5", lw=1)
        ax.set_yticks(y, [c.variant for c in group], fontsize="small")
        ax.set_xlabel("Difference in success rate (percentage points)", fontsize="small")
        ax.set_title(f"Difference to {group[0].reference}", fontsize="medium")
        ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, out_png)


def plot_sweep(sweep: OptionSweep, out_png: Path) -> Path:
    """Success (Avg with its 95% band, each hand as a line) and ms per grasp against the option's
    value: the trade-off a user picks K from. Log x when the values span a decade or more."""
    x = np.array([p.value for p in sweep.points])
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    success_ax, time_ax = fig.subplots(1, 2)
    avg = np.array([[p.average, p.low, p.high] for p in sweep.points]) * 100.0
    success_ax.fill_between(x, avg[:, 1], avg[:, 2], color="0.85", label="Avg, 95% interval")
    success_ax.plot(x, avg[:, 0], "o-", color="k", lw=2, label="Avg", zorder=3)
    for j, hand in enumerate(sweep.hands):
        rate = [100.0 * p.counts[j][0] / p.counts[j][1] if p.counts[j][1] else np.nan for p in sweep.points]
        success_ax.plot(x, rate, "s--", ms=4, lw=1, label=hand)
    default = [p.is_default for p in sweep.points]
    if any(default):
        success_ax.scatter(x[default], avg[default, 0], s=140, facecolors="none", edgecolors="tab:red",
                           zorder=4, label="default")
    success_ax.set_ylabel("Success rate (%)")
    success_ax.set_ylim(bottom=0)
    success_ax.legend(fontsize="x-small")
    time_ax.plot(x, [p.ms_per_grasp for p in sweep.points], "o-", color="tab:blue")
    time_ax.set_ylabel("Generation time (ms per grasp)")
    time_ax.set_ylim(bottom=0)
    for ax in (success_ax, time_ax):
        if x.min() > 0 and x.max() / x.min() >= 10:
            ax.set_xscale("log")
        ax.set_xticks(x, [format_value(v) for v in x])
        ax.minorticks_off()
        ax.set_xlabel(sweep.option)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{sweep.method}: {sweep.option} sweep ({', '.join(sweep.hands)})", fontsize="medium")
    return _save(fig, out_png)


def plot_roc(df: pd.DataFrame, metas: Mapping[str, RunMeta], out_png: Path) -> Path:
    """ROC curves of each grasp metric as a predictor of success, one panel per method (its
    hands pooled), the AUC in the legend (docs/metrics.md)."""
    tr = _trials(df, metas, out_png)
    tr = tr[tr["metrics_version"].notna() & tr["ran"]]
    labels = [lab for lab in sorted(tr["label"].unique(), key=label_sort_key)
              if 0 < tr.loc[tr["label"] == lab, "ok"].sum() < (tr["label"] == lab).sum()]
    if not labels:
        raise GGNError(f"{out_png}: no method has both successes and failures among trials with grasp metrics")
    left_out = f" (the first {MOST_LABELS} of {len(labels)} rows)" if len(labels) > MOST_LABELS else ""
    labels = labels[:MOST_LABELS]
    ncols = min(4, len(labels))
    nrows = -(-len(labels) // ncols)
    fig = Figure(figsize=(4.2 * ncols + 0.5, 4.2 * nrows + 0.4), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, label in zip(axes, labels, strict=False):
        sub = tr[tr["label"] == label]
        ax.plot([0, 1], [0, 1], color="0.6", ls="--", lw=1, label="chance")
        for info in REPORTED:
            curve = roc_curve(sub[info.column].to_numpy(dtype=float), sub["ok"].to_numpy(), info.higher_is_better)
            ax.plot(curve.fpr, curve.tpr, lw=1.5, label=f"{info.label} ({curve.auc:.2f})")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        ax.set_xlabel("False positive rate")
        ax.set_ylabel("True positive rate")
        ax.set_title(f"{label} ({len(sub)} trials)", fontsize="medium")
        ax.legend(fontsize="x-small", loc="lower right", title="metric (AUC)", title_fontsize="x-small")
    for ax in axes[len(labels):]:
        ax.set_visible(False)
    fig.suptitle("Grasp metrics as predictors of simulated success" + left_out, fontsize="medium")
    return _save(fig, out_png)


def write_plots(df: pd.DataFrame, metas: Mapping[str, RunMeta], out_dir: Path, *,
                option_default: OptionDefault = recorded_option_value) -> list[Path]:
    """The figures into ``out_dir``: ``success.png``, ``per_object.png`` and, where the runs
    hold variants of a method beside its default run, ``ablations.png`` and one
    ``sweep_<method>_<option>.png`` per option swept (base hands); ``roc.png`` where a method's
    trials with grasp metrics hold both successes and failures."""
    out_dir = Path(out_dir)
    written = [plot_success(df, metas, out_dir / "success.png"),
               plot_per_object(df, metas, out_dir / "per_object.png")]
    tr = trials_frame(df, metas)
    base = sorted((h for h in tr["hand"].unique() if variant_family(h) is None), key=hand_sort_key)
    comparisons = ablation_comparisons(tr, base, n_boot=2000, seed=0)
    if comparisons:
        written.append(plot_ablations(comparisons, out_dir / "ablations.png"))
    for sweep in option_sweeps(tr, metas, base, n_boot=2000, seed=0, option_default=option_default):
        written.append(plot_sweep(sweep, out_dir / f"sweep_{_file_part(sweep.method)}_{_file_part(sweep.option)}.png"))
    scored = tr[tr["metrics_version"].notna() & tr["ran"]].groupby("label")["ok"].agg(["sum", "size"])
    if ((scored["sum"] > 0) & (scored["sum"] < scored["size"])).any():
        written.append(plot_roc(df, metas, out_dir / "roc.png"))
    return written


def _file_part(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name)
