"""The trials frame: the store's rows joined with their runs' labels, counted one way everywhere.

Counting rule: a trial with a non-null ``failure`` (generator raised, NaN grasp, timeout)
counts as a failure, whatever its ``success`` column says.
"""

from __future__ import annotations

from collections.abc import Mapping

import pandas as pd

from ggn_bench.errors import GGNError
from ggn_bench.hands.names import hand_sort_key, variant_family
from ggn_bench.report.labels import PENETRATION_LIMIT_MM, label_sort_key, run_labels
from ggn_bench.store import METRIC_COLUMNS, RunMeta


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
            "protocol_hash": df["protocol_hash"],
            "palm_pose": df["palm_pose"],
            "q": df["q"],
            # the grasp metrics (docs/metrics.md); NaN where a row has none
            **{col: _numeric(df, col) for col in METRIC_COLUMNS},
        }
    )


def _numeric(df: pd.DataFrame, column: str) -> pd.Series:
    """A numeric column of the rows, NaN where missing (rows written before it existed)."""
    if column not in df:
        return pd.Series(float("nan"), index=df.index)
    return pd.to_numeric(df[column], errors="coerce").astype(float)


def success_flags(df: pd.DataFrame) -> pd.Series:
    """Per trial: it ran (no ``failure``) and succeeded. The one counting rule of report and check."""
    return df["success"].fillna(False).astype(bool) & df["failure"].isna()


def refuse_duplicate_trials(df: pd.DataFrame) -> None:
    dup = df.duplicated(["run_id", "hand", "object", "grasp_index"])
    if dup.any():
        rid = df.loc[dup, "run_id"].iloc[0]
        raise GGNError(f"{rid}: the same trials appear twice (was one run given twice?)")


def refuse_mixed_backends(metas: Mapping[str, RunMeta], where: str) -> None:
    """Refuse runs of more than one simulator backend (``RunMeta.sim_backend``): outcomes near
    the threshold differ between simulators (docs/maniskill.md), so they are compared only when
    asked (``--mix-backends``)."""
    backends = sorted({m.sim_backend for m in metas.values()})
    if len(backends) > 1:
        runs = "; ".join(f"{b}: {', '.join(sorted(r for r, m in metas.items() if m.sim_backend == b))}"
                         for b in backends)
        raise GGNError(f"{where}: runs of different simulator backends ({runs}); outcomes near the success "
                       f"threshold differ between simulators: pass --mix-backends to compare them anyway")


def with_penetration_limit(tr: pd.DataFrame) -> pd.DataFrame:
    """Success redefined as success AND penetration <= limit (unknown penetration fails)."""
    out = tr.copy()
    out["ok"] = tr["ok"] & (tr["penetration_mm"] <= PENETRATION_LIMIT_MM)
    return out


def pair_counts(tr: pd.DataFrame, keys: list[str]) -> dict[tuple[str, ...], tuple[int, int]]:
    """(k, n) per group: successes and trials."""
    agg = tr.groupby(keys, sort=False)["ok"].agg(["sum", "size"])
    return {(idx if isinstance(idx, tuple) else (idx,)): (int(s), int(n))
            for idx, s, n in zip(agg.index, agg["sum"], agg["size"], strict=True)}


# the families the finger-removal tables show (the paper's Table II and its two-finger extension);
# every other variant family is reported under "Topology and shape variation" (report/variation.py)
REMOVAL_FAMILIES = frozenset({"ablation", "two-finger", "finger-removal"})


def hands_in(tr: pd.DataFrame, ablated: bool) -> list[str]:
    """The base hands (``ablated`` False) or the finger-removal variants, in the paper's order."""
    def wanted(h: str) -> bool:
        family = variant_family(h)
        return family in REMOVAL_FAMILIES if ablated else family is None
    return sorted((h for h in tr["hand"].unique() if wanted(h)), key=hand_sort_key)


def shape_variants_in(tr: pd.DataFrame) -> list[str]:
    """The variants of every other family (scaled, finger-scaled, distal, locked, composed)."""
    return sorted((h for h in tr["hand"].unique() if variant_family(h) not in REMOVAL_FAMILIES | {None}),
                  key=hand_sort_key)


def row_labels(tr: pd.DataFrame) -> list[str]:
    """Row order of every table: by label, numbers in it compared as numbers."""
    return sorted(tr["label"].unique(), key=label_sort_key)
