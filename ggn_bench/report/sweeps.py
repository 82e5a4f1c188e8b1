"""Option sweeps: runs of one method that differ in one numeric option, as a curve with intervals."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ggn_bench.report.labels import run_labels
from ggn_bench.report.table import Table, format_rate, ms_per_grasp, num, pct
from ggn_bench.stats import (
    bootstrap_mean_rate_interval,
)
from ggn_bench.store import RunMeta

OptionDefault = Callable[[RunMeta, str], object]


def recorded_option_value(meta: RunMeta, option: str) -> object:
    """The value a run used for ``option``, as the run recorded it (``None`` for a run made before
    runs recorded their resolved options: such a run is not placed on a sweep)."""
    return meta.resolved_options.get(option)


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
            for rid in (r for r in rids if not metas[r].options):
                default = option_default(metas[rid], option)
                if _is_number(default):
                    members[float(default)] = (labels[rid], True)  # preferred over a run setting it
            if len(members) >= 3:  # two points are an ablation, which has its own table
                found[(str(method), option)] = dict(sorted(members.items()))
    return found


def option_sweeps(tr: pd.DataFrame, metas: Mapping[str, RunMeta], hands: list[str], *, n_boot: int, seed: int,
                  option_default: OptionDefault = recorded_option_value) -> list[OptionSweep]:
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
                                     est, lo, hi, ms_per_grasp(on_shared[on_shared["label"] == label])))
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
                 f"{100 * p.average:.2f} [{pct(p.low)}, {pct(p.high)}]",
                 num(p.ms_per_grasp, 1)] for p in sw.points]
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
